"""Every figure the tools draw (`--plot FILE.png`). matplotlib renders off-screen (Agg); a
plotting module is imported only when a figure is asked for."""

import matplotlib

matplotlib.use("Agg")
