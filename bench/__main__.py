"""`python -m grasp_bench.bench` runs the CLI."""

import sys

from grasp_bench.bench.cli import main

sys.exit(main())
