"""Session-wide test setup."""

import os

# MuJoCo picks its OpenGL platform when first imported (Fetch tests import it early): offscreen EGL for the
# rendering tests, unless the machine says otherwise.
os.environ.setdefault("MUJOCO_GL", "egl")
# The fixed-seed log fixtures (tests/data, compared exactly) were recorded with PyTorch's AVX2 CPU kernels; its
# AVX-512 kernels round some vectorised ops differently (sac_retrace's logs differ in the 7th digit on an AVX-512
# machine and match with AVX2). Pin the kernels before torch is imported, unless the machine says otherwise, so
# that the exact comparison means the same on every x86 machine.
os.environ.setdefault("ATEN_CPU_CAPABILITY", "avx2")
