"""``import tactile`` and the Rust-backed analysis work where torch cannot be imported."""

from __future__ import annotations

import subprocess
import sys
import textwrap

_PROGRAM = textwrap.dedent(
    """
    import sys

    # `None` in sys.modules makes every `import torch` raise ImportError.
    for name in ("torch", "onnx", "onnxscript", "onnxruntime"):
        sys.modules[name] = None

    import numpy as np
    import tactile

    rng = np.random.default_rng(0)
    x = rng.normal(size=(30, 2))
    y = np.sin(x[:, :1])
    h = tactile.Hyperparameters("squared-exponential", 1.0, [1.0], 1e-3)
    gp, _ = tactile.GaussianProcess.optimise(x, y, h, restarts=1)
    mean, std = gp.predict(x[:3])
    assert mean.shape == (3, 1) and std.shape == (3, 1)
    try:
        import torch  # noqa: F401
    except ImportError:
        pass
    else:
        raise AssertionError("torch was importable; the guard did not work")
    assert "torch" not in {m for m, v in sys.modules.items() if v is not None}
    print("ok")
    """
)


def test_tactile_imports_and_fits_a_gp_without_torch() -> None:
    done = subprocess.run([sys.executable, "-c", _PROGRAM], capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"
