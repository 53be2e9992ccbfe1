"""Test configuration: a non-interactive matplotlib backend before anything imports pyplot."""

import matplotlib

matplotlib.use("Agg")
