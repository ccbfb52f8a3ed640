"""python -m fpijax.cli"""

from fpijax.cli import main

raise SystemExit(main())
