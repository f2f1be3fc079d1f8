"""``python -m handdyn``: the command line."""

from handdyn.cli import main

raise SystemExit(main())
