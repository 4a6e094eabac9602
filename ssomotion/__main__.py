from ssomotion.cli import main

raise SystemExit(main())
