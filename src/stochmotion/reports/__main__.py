"""python -m stochmotion.reports: Tables 1-3 and Figures 4-6 from finished runs (`stochmotion.reports.cli`)."""

import sys

from stochmotion.reports.cli import main

sys.exit(main())
