"""``python -m shield`` runs the command line."""

from .cli import main

raise SystemExit(main())
