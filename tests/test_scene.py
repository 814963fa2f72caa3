import math

import pytest

from hybridshear.scene import Scene, SceneError


def test_defaults_valid():
    s = Scene()
    assert s.n_particles == 500 and s.e_t == -1.0 and s.inertia == 0.1
    assert math.isclose(s.number_density, 6 * 0.5 / math.pi)


@pytest.mark.parametrize("name,value", [
    ("phi", 0.0), ("phi", 0.64), ("phi", -0.1), ("phi", float("nan")), ("phi", "abc"),
    ("e_n", 0.0), ("e_n", 1.01), ("e_t", -1.5), ("e_t", 2), ("inertia", 0.0), ("inertia", 0.3),
    ("n_particles", 16), ("shear_rate", -1.0), ("shear_rate", float("inf")),
    ("collapse_guard", "magic"), ("produce", -5), ("equilibrate", -1),
])
def test_invalid_values_name_parameter_and_range(name, value):
    with pytest.raises(SceneError) as exc:
        Scene(**{name: value})
    msg = str(exc.value)
    assert name in msg and "allowed" in msg and "\n" not in msg


def test_non_fcc_n_names_nearest():
    with pytest.raises(SceneError, match=r"n_particles=400 .* 256 and 500"):
        Scene(n_particles=400)


def test_valid_extremes():
    Scene(e_n=1.0, e_t=1.0, phi=0.62, inertia=0.25)
    Scene(e_t=-1.0, n_particles=32)


def test_toml_round_trip(tmp_path):
    s = Scene(phi=0.45, e_n=0.8, e_t=1.0, n_particles=256, seed=7)
    p = tmp_path / "s.toml"
    p.write_text(s.to_toml())
    assert Scene.from_toml(p) == s


def test_corrupt_toml_names_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("phi = = 3")
    with pytest.raises(SceneError, match="bad.toml"):
        Scene.from_toml(p)
    p.write_text("phi = 0.9")
    with pytest.raises(SceneError, match="bad.toml.*phi"):
        Scene.from_toml(p)
    p.write_text("bogus = 1")
    with pytest.raises(SceneError, match="bogus"):
        Scene.from_toml(p)


@pytest.mark.parametrize("text", ["", "# nothing yet\n", "[scene]\n"])
def test_an_empty_scene_file_is_refused_not_read_as_the_defaults(tmp_path, text):
    # `hybridshear edmd --scene empty.toml` ran the default scene (exit 0)
    p = tmp_path / "empty.toml"
    p.write_text(text)
    with pytest.raises(SceneError, match="empty.toml: holds no scene keys"):
        Scene.from_toml(p)


def test_every_method_has_the_same_default_phi():
    """One default state point: `theory` used 0.2 where every other command used 0.5."""
    import dataclasses

    from hybridshear import methods
    defaults = {}
    for name in methods.names():
        cls = methods.get(name).scene_class
        defaults[name] = {f.name: f.default for f in dataclasses.fields(cls)}["phi"]
    assert set(defaults.values()) == {0.5}, defaults
