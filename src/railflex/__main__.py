"""``python -m railflex``."""

from railflex.cli import main

raise SystemExit(main())
