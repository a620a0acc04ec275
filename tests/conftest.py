"""Shared test set-up: headless SDL, engine temp files kept out of the working tree, a picture cache of the session's own."""

import atexit
import os
import shutil
import tempfile

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
# Pages built by the tests cache their pictures here, not in the user's cache (langgoal_envs.leaderboard.picture_cache).
if "LANGGOAL_CACHE_DIR" not in os.environ:
    os.environ["LANGGOAL_CACHE_DIR"] = tempfile.mkdtemp(prefix="langgoal-test-cache-")
    atexit.register(shutil.rmtree, os.environ["LANGGOAL_CACHE_DIR"], True)
