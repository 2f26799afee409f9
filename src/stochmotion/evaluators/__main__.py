"""python -m stochmotion.evaluators {action,quality} ... (`stochmotion.evaluators.cli`)."""

import sys

from stochmotion.evaluators.cli import main

sys.exit(main())
