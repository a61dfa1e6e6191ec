"""Settings for the whole suite: property tests are seeded, so a run in CI is repeatable.

`HYPOTHESIS_PROFILE=explore python -m pytest ...` searches with fresh random inputs
instead; what it finds goes into a test as an example.
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
