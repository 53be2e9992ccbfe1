"""Test configuration: a non-interactive matplotlib backend, before pyplot loads.

The BLAS thread count is left as the user's machine has it (the README's test command sets no
variable); tests whose outcome could depend on it are fixed at their root instead.
"""

import matplotlib

matplotlib.use("Agg")
