"""Shared set-up of all tests: the hypothesis profiles.

``HYPOTHESIS_PROFILE=mutation`` (set by scripts/mutation.sh) runs fewer, derandomised
examples, does not shrink a failure (a killed mutant needs only one) and keeps no example
database.
"""

from __future__ import annotations

import os

from hypothesis import Phase, settings

settings.register_profile(
    "mutation",
    max_examples=15,
    derandomize=True,
    database=None,
    phases=(Phase.explicit, Phase.generate),
    deadline=None,
)
if os.environ.get("HYPOTHESIS_PROFILE"):
    settings.load_profile(os.environ["HYPOTHESIS_PROFILE"])
