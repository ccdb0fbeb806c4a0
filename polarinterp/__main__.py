from polarinterp.cli import main

raise SystemExit(main())
