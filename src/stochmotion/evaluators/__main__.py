"""python -m stochmotion.evaluators {action,quality,position-action} ... (`stochmotion.evaluators.cli`)."""

import sys

from stochmotion.evaluators.cli import main

sys.exit(main())
