"""python -m stochmotion.reports: Tables 1-3 and Figures 4-6 from finished runs (`stochmotion.reports.tables`)."""

import sys

from stochmotion.reports.tables import main

sys.exit(main())
