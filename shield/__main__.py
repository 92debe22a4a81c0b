"""``python -m shield`` runs the command line."""

from shield.cli.main import main

raise SystemExit(main())
