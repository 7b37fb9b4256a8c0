"""Session-wide test setup."""
import os

# MuJoCo picks its OpenGL platform when first imported (Fetch tests import it early): offscreen EGL for the
# rendering tests, unless the machine says otherwise.
os.environ.setdefault("MUJOCO_GL", "egl")
