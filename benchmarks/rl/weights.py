"""An agent's policy as data: a JSON spec of the SB3 policy and its weights as safetensors.

SB3's ``model.zip`` pickles objects (the spaces, ``lr_schedule``) with cloudpickle, so loading
one runs whatever code it carries. Scoring never loads it: :func:`policy_spec` describes the
policy in plain JSON (class, spaces' shapes and bounds, net_arch, activation, ...),
:func:`weights_bytes` serialises its ``state_dict`` as safetensors (tensors only, no code), and
:func:`rebuild` constructs the policy class from the spec, from a whitelist of classes and
bounded sizes, and loads the weights into it. The rebuilt policy's ``predict`` is the one SB3's
``model.predict`` calls, so the deterministic actions are the trained ones.

The weights file is user input too: :func:`check_safetensors` reads its header before any
library parses a byte of it, and :func:`load_weights` loads it only into the parameters the
policy has, of the shapes it has, with finite values.
"""

from __future__ import annotations

import math
import re

import numpy as np

from ...fitting.files import parse_json
from ...robots.validation import json_number, json_numbers, printable

WEIGHTS = "policy.safetensors"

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
                         f"got {printable(shape, 60)}")
    if spec["dtype"] not in ("float32", "float64"):
        raise ValueError(f"policy {name} dtype must be float32 or float64, got "
                         f"{printable(spec['dtype'], 40)}")
    if not (json_numbers(spec["low"], tuple(shape)) and json_numbers(spec["high"], tuple(shape))):
        raise ValueError(f"policy {name} bounds must be {shape[0]} finite numbers each")
    low = np.asarray(spec["low"], dtype=spec["dtype"])
    high = np.asarray(spec["high"], dtype=spec["dtype"])
    if not np.all(low <= high):
        raise ValueError(f"policy {name} bounds must be {shape[0]} numbers each, low <= high")
    return gym.spaces.Box(low, high, dtype=spec["dtype"])


def _arch(value):
    def layers(v):
        if (not isinstance(v, list) or len(v) > MAX_LAYERS
                or not all(isinstance(u, int) and not isinstance(u, bool)
                           and 1 <= u <= MAX_UNITS for u in v)):
            raise ValueError(f"policy net_arch must be at most {MAX_LAYERS} layers of 1 to "
                             f"{MAX_UNITS} units, got {printable(value, 80)}")
        return v

    if isinstance(value, dict):
        if not value or not set(value) <= {"pi", "vf", "qf"}:
            raise ValueError(f"policy net_arch keys must be pi, vf or qf, got "
                             f"{printable(value, 80)}")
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
        raise ValueError(f"policy kwargs: unknown {printable(extra, 80)}; allowed: "
                         f"{', '.join(kinds)}")
    for key, value in kwargs.items():
        kind = kinds[key]
        if kind == "arch":
            _arch(value)
        elif kind == "activation":
            if value not in ACTIVATIONS:
                raise ValueError(f"policy activation_fn must be one of {', '.join(ACTIVATIONS)}"
                                 f", got {printable(value, 40)}")
        elif kind is bool:
            if not isinstance(value, bool):
                raise ValueError(f"policy {key} must be true or false, got "
                                 f"{printable(value, 40)}")
        elif kind is int:
            if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= 10:
                raise ValueError(f"policy {key} must be an integer in 1..10, got "
                                 f"{printable(value, 40)}")
        elif not json_number(value, -100, 100):
            raise ValueError(f"policy {key} must be a finite number in [-100, 100], got "
                             f"{printable(value, 40)}")
    return spec


#: the tensor dtypes a policy's weights may hold (floats: SB3 trains float32 on the CPU), and
#: the bytes of one value of each
DTYPES = {"F16": 2, "BF16": 2, "F32": 4, "F64": 8}
#: a parameter name of a torch module ("mlp_extractor.policy_net.0.weight"): no "/" or ".."
PARAMETER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z0-9_]+)*")
#: most tensors, header bytes, dimensions and name length a weights file may have (a policy
#: has ~20 tensors)
MAX_TENSORS, MAX_HEADER_BYTES, MAX_DIMS, MAX_NAME = 1024, 1 << 20, 8, 200


def check_safetensors(data: bytes, expected: dict) -> dict:
    """The tensors ({name: {dtype, shape, data_offsets}}) the safetensors ``data`` declares,
    checked before any library parses it: the header's length within the file, strict JSON,
    parameter names, float dtypes, offsets that tile the data (each span the size of its
    tensor's shape and dtype), and exactly the names and shapes ``expected`` ({name: shape}).
    ValueError says what is wrong."""
    if len(data) < 8:
        raise ValueError(f"{WEIGHTS} is not a safetensors file (shorter than its 8-byte header "
                         f"length)")
    size = int.from_bytes(data[:8], "little")
    if size > min(len(data) - 8, MAX_HEADER_BYTES):
        raise ValueError(f"{WEIGHTS} is not a safetensors file (a header of {size} bytes, in a "
                         f"file of {len(data)} bytes)")
    header = data[8:8 + size]
    try:
        header.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{WEIGHTS} is not a safetensors file (its header is not UTF-8 "
                         f"text)") from None
    if not header.startswith(b"{"):
        raise ValueError(f"{WEIGHTS} is not a safetensors file (its header is not a JSON "
                         f"object)")
    tensors = parse_json(header, f"the header of {WEIGHTS}", depth=3, items=16 * MAX_TENSORS)
    if not isinstance(tensors, dict):
        raise ValueError(f"the header of {WEIGHTS} is not a JSON object")
    metadata = tensors.pop("__metadata__", {})
    if not isinstance(metadata, dict) or not all(isinstance(v, str) for v in metadata.values()):
        raise ValueError(f"the __metadata__ of {WEIGHTS} must map names to strings")
    if len(tensors) > MAX_TENSORS:
        raise ValueError(f"{WEIGHTS} holds {len(tensors)} tensors, more than {MAX_TENSORS}")
    body = len(data) - 8 - size
    spans = []
    for name, info in tensors.items():
        if len(name) > MAX_NAME or not PARAMETER.fullmatch(name):
            raise ValueError(f"{WEIGHTS} holds a tensor named {printable(name, 80)}, which is not "
                             f"a parameter name")
        if not isinstance(info, dict) or set(info) != {"dtype", "shape", "data_offsets"}:
            raise ValueError(f"{WEIGHTS}: tensor {name} must have exactly dtype, shape and "
                             f"data_offsets")
        dtype, shape, offsets = info["dtype"], info["shape"], info["data_offsets"]
        if not isinstance(dtype, str) or dtype not in DTYPES:
            raise ValueError(f"{WEIGHTS}: tensor {name} has dtype {printable(dtype, 40)}; "
                             f"allowed: {', '.join(DTYPES)}")
        if not (isinstance(shape, list) and len(shape) <= MAX_DIMS
                and all(json_number(d, 0, body) and isinstance(d, int) for d in shape)):
            raise ValueError(f"{WEIGHTS}: tensor {name} must have a shape of at most {MAX_DIMS} "
                             f"sizes in [0, {body}]")
        if not (isinstance(offsets, list) and len(offsets) == 2
                and all(json_number(x, 0, body) and isinstance(x, int) for x in offsets)
                and offsets[0] <= offsets[1]):
            raise ValueError(f"{WEIGHTS}: tensor {name} must have data_offsets [begin, end] "
                             f"within the {body} bytes of data")
        if offsets[1] - offsets[0] != math.prod(shape) * DTYPES[dtype]:
            raise ValueError(f"{WEIGHTS}: tensor {name} spans {offsets[1] - offsets[0]} bytes, "
                             f"not the {math.prod(shape) * DTYPES[dtype]} of its shape and dtype")
        spans.append((offsets[0], offsets[1], name))
    end = 0
    for begin, stop, name in sorted(spans):
        if begin != end:
            raise ValueError(f"{WEIGHTS}: the tensors' data overlap or leave gaps (tensor {name} "
                             f"begins at byte {begin}, not {end})")
        end = stop
    if end != body:
        raise ValueError(f"{WEIGHTS} has {body - end} bytes after its last tensor")
    missing, unknown = set(expected) - set(tensors), set(tensors) - set(expected)
    if missing or unknown:
        found = " and ".join(f"{what} {_some(names)}" for what, names in (
            ("lacks", missing), ("holds the unknown", unknown)) if names)
        raise ValueError(f"the weights do not fit the card's policy: {WEIGHTS} {found}")
    for name, want in expected.items():
        if tuple(tensors[name]["shape"]) != tuple(want):
            raise ValueError(f"the weights do not fit the card's policy: tensor {name} has "
                             f"shape {tensors[name]['shape']}, the policy's is {list(want)}")
    return tensors


def _some(names) -> str:
    names = sorted(names)
    return ", ".join(names[:3]) + (f" (and {len(names) - 3} more)" if len(names) > 3 else "")


def build_error(err: Exception) -> ValueError:
    """The one-line error of a policy the card describes that SB3 does not build."""
    return ValueError(f"the card's policy cannot be built ({type(err).__name__}: "
                      f"{printable(err, 120)})")


#: what SB3 raises for constructor arguments it refuses
BUILD_ERRORS = (TypeError, ValueError, RuntimeError, AssertionError, KeyError)


def load_weights(policy, data: bytes) -> None:
    """Load the safetensors ``data`` into the torch module ``policy``: the header is checked
    against the module's own parameters first (:func:`check_safetensors`), then every value
    must be finite (a NaN weight would score as a policy that acts)."""
    import torch
    from safetensors import SafetensorError
    from safetensors.torch import load

    check_safetensors(data, {k: tuple(v.shape) for k, v in policy.state_dict().items()})
    try:
        state = load(data)
    except SafetensorError as err:  # what the checks above did not foresee
        raise ValueError(f"{WEIGHTS} is not a valid safetensors file ({printable(err, 120)})"
                         ) from None
    bad = next((k for k, v in state.items() if not torch.isfinite(v).all()), None)
    if bad is not None:
        raise ValueError(f"{WEIGHTS}: tensor {bad} holds NaN or infinite values")
    policy.load_state_dict(state, strict=True)


def rebuild(spec: dict, algo: str, data: bytes):
    """The SB3 policy of ``spec`` with the safetensors ``data`` loaded (eval mode, CPU)."""
    import torch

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
    except BUILD_ERRORS as err:
        raise build_error(err) from None
    load_weights(policy, data)
    policy.set_training_mode(False)
    return policy
