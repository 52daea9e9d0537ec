"""The neural MPC on a chosen torch device: "auto" is the CPU where there is no CUDA (the same plans,
bit for bit, as an explicit "cpu"), bad devices are refused by name, and where a GPU is present its
plans equal the CPU's to float rounding for all three architectures (CI has no GPU: those skip)."""

import numpy as np
import pytest
import torch

from vexcite.models import ModelSettings, build_model, stack_models
from vexcite.mpc import GradientSettings, NeuralMPC, horizon_band

NORM = {"T": (21.0, 2.0), "T_out": (2.0, 5.0), "Q_dir": (40.0, 100.0), "Q_dif": (30.0, 50.0), "u": (0.5, 0.3)}
SETTINGS = {"mlp": ModelSettings("mlp", hidden=16, layers=2),
            "lstm": ModelSettings("lstm", hidden=16, layers=1),
            "transformer": ModelSettings("transformer", hidden=16, layers=1, heads=2)}
needs_cuda = pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")


def _models(arch, n=2):
    out = []
    for seed in range(n):
        torch.manual_seed(seed)
        out.append(build_model(SETTINGS[arch], NORM))
    return stack_models(out) if n > 1 else out[0]


def _step_inputs(model, B=6, seed=0):
    """One MPC step's inputs: a lookback of plausible measurements, a forecast, the comfort band."""
    rng = np.random.default_rng(seed)
    L, H = model.settings.lookback, model.settings.horizon
    lb = np.stack([21 + rng.normal(0, 0.5, (B, L)), rng.normal(2, 3, (B, L)), rng.uniform(0, 200, (B, L)),
                   rng.uniform(0, 80, (B, L)), rng.uniform(0, 1, (B, L))], axis=2)
    fw = np.stack([rng.normal(2, 3, (B, H)), rng.uniform(0, 200, (B, H)), rng.uniform(0, 80, (B, H))], axis=2)
    lo, hi = horizon_band(6 * 3600.0, H)
    return lb, fw, lo, hi, np.full(B, 0.4)


def _plan(model, device, iterations=20):
    mpc = NeuralMPC(model, settings=GradientSettings(iterations=iterations), device=device)
    plan, info = mpc.mpc.plan(*_step_inputs(model))
    return plan, info


def test_auto_is_the_cpu_without_cuda_and_gives_its_plans():
    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA: 'auto' is the GPU here (see the CUDA tests)")
    model = _models("mlp")
    a, ia = _plan(model, "auto")
    c, ic = _plan(model, "cpu")
    assert NeuralMPC(model).device == torch.device("cpu")
    np.testing.assert_array_equal(a, c)
    np.testing.assert_array_equal(ia["T_hat"], ic["T_hat"])
    with pytest.raises(RuntimeError, match="device='cuda' asked for, but CUDA is not available"):
        NeuralMPC(model, device="cuda")


def test_a_bad_device_is_refused_by_name():
    model = _models("mlp", n=1)
    for bad in ("gpu", "cuda:0 ", 0, None):
        with pytest.raises(ValueError, match=r"device must be one of \('auto', 'cpu', 'cuda'\), got"):
            NeuralMPC(model, device=bad)


@needs_cuda
@pytest.mark.parametrize("arch", ["mlp", "lstm", "transformer"])
def test_cuda_plans_equal_the_cpu_plans_to_float_rounding(arch):
    model = _models(arch)
    cpu_plan, cpu_info = _plan(model, "cpu", iterations=5)
    gpu_plan, gpu_info = _plan(model, "cuda", iterations=5)
    assert next(model.parameters()).device.type == "cpu"  # the caller's model stays where it was
    assert isinstance(gpu_plan, np.ndarray) and isinstance(gpu_info["T_hat"], np.ndarray)
    np.testing.assert_allclose(gpu_info["cost"], cpu_info["cost"], rtol=1e-3)
    np.testing.assert_allclose(gpu_plan, cpu_plan, atol=2e-3)
    np.testing.assert_allclose(gpu_info["T_hat"], cpu_info["T_hat"], atol=2e-3)
