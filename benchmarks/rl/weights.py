"""An agent's policy as data: a JSON spec of the SB3 policy and its weights as safetensors.

SB3's ``model.zip`` pickles objects (the spaces, ``lr_schedule``) with cloudpickle, so loading
one runs whatever code it carries. Scoring never loads it: :func:`policy_spec` describes the
policy in plain JSON (class, spaces' shapes and bounds, net_arch, activation, ...),
:func:`weights_bytes` serialises its ``state_dict`` as safetensors (tensors only, no code), and
:func:`rebuild` constructs the policy class from the spec, from a whitelist of classes and
bounded sizes, and loads the weights into it. The rebuilt policy's ``predict`` is the one SB3's
``model.predict`` calls, so the deterministic actions are the trained ones.
"""

from __future__ import annotations

import math

import numpy as np

#: algo key -> SB3 policy class name (the "MlpPolicy" of each)
POLICY_CLASSES = {"ppo": "ActorCriticPolicy", "sac": "SACPolicy"}
#: activation names a spec may use (torch.nn classes)
ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU", "GELU", "SiLU")
#: bounds on what a spec may ask to build (a card is user input: no 10^9-unit layer)
MAX_LAYERS, MAX_UNITS, MAX_SPACE = 8, 4096, 1024
#: constructor keywords of each class, with their kind
KWARGS = {
    "ActorCriticPolicy": {"net_arch": "arch", "activation_fn": "activation", "use_sde": bool,
                          "log_std_init": float, "squash_output": bool, "full_std": bool,
                          "use_expln": bool, "ortho_init": bool, "normalize_images": bool},
    "SACPolicy": {"net_arch": "arch", "activation_fn": "activation", "use_sde": bool,
                  "log_std_init": float, "use_expln": bool, "clip_mean": float,
                  "n_critics": int, "normalize_images": bool},
}


def _box(space) -> dict:
    return {"shape": list(space.shape), "low": space.low.ravel().tolist(),
            "high": space.high.ravel().tolist(), "dtype": str(space.dtype)}


def policy_spec(model, algo: str) -> dict:
    """The JSON description of ``model.policy`` that :func:`rebuild` constructs it from."""
    cls = POLICY_CLASSES[algo]
    params = model.policy._get_constructor_parameters()
    kwargs = {}
    for key in KWARGS[cls]:
        value = params.get(key)
        if key == "activation_fn":
            value = value.__name__
        if value is not None:
            kwargs[key] = value
    return {"class": cls, "observation_space": _box(model.observation_space),
            "action_space": _box(model.action_space), "kwargs": kwargs}


def weights_bytes(policy) -> bytes:
    """The policy's ``state_dict`` as safetensors bytes."""
    from safetensors.torch import save

    return save({k: v.detach().cpu().contiguous() for k, v in policy.state_dict().items()})


# -- checks: a spec is user input ---------------------------------------------------------------
def _space(spec, name: str):
    import gymnasium as gym

    if not isinstance(spec, dict) or set(spec) != {"shape", "low", "high", "dtype"}:
        raise ValueError(f"policy {name} must be an object with shape, low, high and dtype")
    shape = spec["shape"]
    if (not isinstance(shape, list) or len(shape) != 1 or not isinstance(shape[0], int)
            or isinstance(shape[0], bool) or not 1 <= shape[0] <= MAX_SPACE):
        raise ValueError(f"policy {name} shape must be [d] with 1 <= d <= {MAX_SPACE}, "
                         f"got {shape!r}")
    if spec["dtype"] not in ("float32", "float64"):
        raise ValueError(f"policy {name} dtype must be float32 or float64, got {spec['dtype']!r}")
    try:
        low = np.asarray(spec["low"], dtype=spec["dtype"])
        high = np.asarray(spec["high"], dtype=spec["dtype"])
    except (TypeError, ValueError):
        raise ValueError(f"policy {name} bounds must be lists of numbers") from None
    if low.shape != tuple(shape) or high.shape != tuple(shape) or not np.all(low <= high) \
            or np.isnan(low).any() or np.isnan(high).any():
        raise ValueError(f"policy {name} bounds must be {shape[0]} numbers each, low <= high")
    return gym.spaces.Box(low, high, dtype=spec["dtype"])


def _arch(value):
    def layers(v):
        if (not isinstance(v, list) or len(v) > MAX_LAYERS
                or not all(isinstance(u, int) and not isinstance(u, bool)
                           and 1 <= u <= MAX_UNITS for u in v)):
            raise ValueError(f"policy net_arch must be at most {MAX_LAYERS} layers of 1 to "
                             f"{MAX_UNITS} units, got {value!r}")
        return v

    if isinstance(value, dict):
        if not value or not set(value) <= {"pi", "vf", "qf"}:
            raise ValueError(f"policy net_arch keys must be pi, vf or qf, got {value!r}")
        return {k: layers(v) for k, v in value.items()}
    return layers(value)


def check_spec(spec, algo: str) -> dict:
    """``spec`` checked against the whitelist for ``algo``; ValueError says what is wrong."""
    if not isinstance(spec, dict) or set(spec) != {"class", "observation_space",
                                                   "action_space", "kwargs"}:
        raise ValueError("policy must be an object with class, observation_space, "
                         "action_space and kwargs")
    if spec["class"] != POLICY_CLASSES.get(algo):
        raise ValueError(f"policy class {spec['class']!r} is not the one of algo {algo!r} "
                         f"({POLICY_CLASSES.get(algo)})")
    _space(spec["observation_space"], "observation_space")
    action = _space(spec["action_space"], "action_space")
    if not (np.all(np.isfinite(action.low)) and np.all(np.isfinite(action.high))):
        raise ValueError("policy action_space bounds must be finite")
    kinds, kwargs = KWARGS[spec["class"]], spec["kwargs"]
    if not isinstance(kwargs, dict) or not set(kwargs) <= set(kinds):
        extra = sorted(set(kwargs) - set(kinds)) if isinstance(kwargs, dict) else kwargs
        raise ValueError(f"policy kwargs: unknown {extra!r}; allowed: {', '.join(kinds)}")
    for key, value in kwargs.items():
        kind = kinds[key]
        if kind == "arch":
            _arch(value)
        elif kind == "activation":
            if value not in ACTIVATIONS:
                raise ValueError(f"policy activation_fn must be one of {', '.join(ACTIVATIONS)}"
                                 f", got {value!r}")
        elif kind is bool:
            if not isinstance(value, bool):
                raise ValueError(f"policy {key} must be true or false, got {value!r}")
        elif kind is int:
            if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= 10:
                raise ValueError(f"policy {key} must be an integer in 1..10, got {value!r}")
        elif (not isinstance(value, (int, float)) or isinstance(value, bool)
              or not math.isfinite(value) or abs(value) > 100):
            raise ValueError(f"policy {key} must be a finite number in [-100, 100], got {value!r}")
    return spec


def rebuild(spec: dict, algo: str, data: bytes):
    """The SB3 policy of ``spec`` with the safetensors ``data`` loaded (eval mode, CPU)."""
    import torch
    from safetensors import SafetensorError
    from safetensors.torch import load

    check_spec(spec, algo)
    from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
    from stable_baselines3.sac.policies import SACPolicy

    cls: type[BasePolicy] = ActorCriticPolicy if spec["class"] == "ActorCriticPolicy" else SACPolicy
    kwargs = dict(spec["kwargs"])
    if "activation_fn" in kwargs:
        kwargs["activation_fn"] = getattr(torch.nn, kwargs["activation_fn"])
    try:
        policy = cls(_space(spec["observation_space"], "observation_space"),
                     _space(spec["action_space"], "action_space"), lambda _: 0.0, **kwargs)
    except (TypeError, ValueError, RuntimeError, AssertionError) as err:
        raise ValueError(f"the card's policy cannot be built ({type(err).__name__}: "
                         f"{str(err)[:120]})") from None
    try:
        state = load(data)
        policy.load_state_dict(state, strict=True)
    except (SafetensorError, RuntimeError, ValueError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ValueError(f"weights do not fit the policy of the card ({first})") from None
    policy.set_training_mode(False)
    return policy
