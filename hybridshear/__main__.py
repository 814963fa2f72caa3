"""``python -m hybridshear`` is ``hybridshear``."""
import signal
import sys


def _terminated(signum, frame):
    from hybridshear.errors import Terminated
    raise Terminated(signum)


# the command line's own import (~0.05 s) answers SIGINT and SIGTERM as the commands do; from
# cli.main on, its handlers take over (it installs SIGTERM's only over the default one)
_default_term = signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
if _default_term:
    signal.signal(signal.SIGTERM, _terminated)
try:
    from hybridshear.cli import main
except KeyboardInterrupt as exc:
    signum = getattr(exc, "signum", None)
    print(f"hybridshear: interrupted{f' (signal {signum})' if signum else ''}", file=sys.stderr)
    sys.exit(128 + (signum or 2))
finally:
    if _default_term:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)

sys.exit(main())
