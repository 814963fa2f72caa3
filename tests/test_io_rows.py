"""CSV tables of result rows."""
import csv

from hybridshear.io.rows import write_rows


def test_rows_round_trip_with_float_format_and_none(tmp_path):
    rows = [{"phi": 0.1, "n": 500, "eta": 1.23456789, "note": None},
            {"phi": 0.2, "n": 256, "eta": 2.0, "note": "x"}]
    p = tmp_path / "t.csv"
    write_rows(p, rows)
    got = list(csv.DictReader(open(p)))
    assert list(got[0]) == ["phi", "n", "eta", "note"]
    assert got[0] == {"phi": "0.1", "n": "500", "eta": "1.23457", "note": ""}
    write_rows(p, rows, "{:.4f}", none="none")
    got = list(csv.DictReader(open(p)))
    assert got[0]["eta"] == "1.2346" and got[0]["note"] == "none" and got[1]["note"] == "x"
    assert got[1]["n"] == "256"  # ints are not float-formatted
