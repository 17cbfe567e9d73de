"""Model configurations: YAML files in config/models/ -> ModelSpec -> CompiledModel.

YAML schema (see config/models/base.yaml, commented):
  name, description
  extends: parent model name (optional). Lists (estimators, interconnections, goals) are
    inherited unless given; in a given list a plain string takes the parent's entry of that name,
    a mapping defines a new entry, and a mapping with `like: <name>` is the parent's entry of
    that name with the mapping's keys replaced. `params` and `channel_sizes` merge (child wins).
  action: {labels: [...], limits: [{indices: [...], param: name}, ...]}
  channel_sizes: {channel: size}
  estimators: [{name, labels, forward, inputs, process_noise, prior: {mean, std}, angles}]
  interconnections: [{name, constraint, estimators, channels, noise}]
  goals: [{name, fn, weight, args}]
  params: {name: number or list}
Function names: "module.function" inside aicon_ros.core.regularities (forward models,
constraints) or aicon_ros.core.goals (goal fns: plain "function"); or "package.module:function".
"""

import importlib
from functools import lru_cache

import yaml

from aicon_ros.config import config_names, find_config
from aicon_ros.core.network import CompiledModel
from aicon_ros.core.spec import EstimatorSpec, GoalSpec, InterconnectionSpec, LimitSpec, ModelSpec

_LIST_KEYS = ("estimators", "interconnections", "goals")


def model_names():
    """Every model name that resolves (:func:`aicon_ros.config.config_names`)."""
    return config_names("models")


def _find(name_or_path):
    """A model's YAML: path, $AICON_MODEL_PATH, source tree, installed share directory
    (:func:`aicon_ros.config.find_config`)."""
    return find_config("models", name_or_path)


def _resolve_fn(ref, default_pkg):
    if ":" in ref:
        mod, fn = ref.split(":", 1)
    elif "." in ref:
        mod, fn = ref.rsplit(".", 1)
        mod = f"{default_pkg}.{mod}"
    else:
        mod, fn = default_pkg, ref
    try:
        return getattr(importlib.import_module(mod), fn)
    except (ImportError, AttributeError) as e:
        raise ValueError(f"cannot resolve function {ref!r}: {e}") from e


def _substitute(value, var, x):
    if isinstance(value, str):
        return value.replace("{" + var + "}", str(x))
    if isinstance(value, list):
        return [_substitute(v, var, x) for v in value]
    if isinstance(value, dict):
        return {_substitute(k, var, x): _substitute(v, var, x) for k, v in value.items()}
    return value


def _foreach_values(spec, where):
    if not isinstance(spec, dict) or "var" not in spec or "values" not in spec:
        raise ValueError(f"{where}: foreach needs {{var: name, values: [...]}}")
    return spec["var"], list(spec["values"])


def expand_foreach(raw, where="model"):
    """Expand `foreach: {var: i, values: [...]}` in list entries (one entry per value) and in
    the channel_sizes/params mappings (every key containing {i}), replacing "{i}" in strings."""
    out = dict(raw)
    for key in _LIST_KEYS:
        items = []
        for entry in raw.get(key, []) or []:
            if isinstance(entry, dict) and "foreach" in entry:
                var, values = _foreach_values(entry["foreach"], f"{where}: {key}")
                body = {k: v for k, v in entry.items() if k != "foreach"}
                items += [_substitute(body, var, x) for x in values]
            else:
                items.append(entry)
        if key in raw:
            out[key] = items
    for key in ("channel_sizes", "params"):
        mapping = raw.get(key)
        if isinstance(mapping, dict) and "foreach" in mapping:
            var, values = _foreach_values(mapping["foreach"], f"{where}: {key}")
            expanded = {}
            for k, v in mapping.items():
                if k == "foreach":
                    continue
                if "{" + var + "}" in k:
                    for x in values:
                        expanded[_substitute(k, var, x)] = _substitute(v, var, x)
                else:
                    expanded[k] = v
            out[key] = expanded
    return out


def load_raw(name_or_path, _seen=()):
    """The merged YAML mapping of a model (after `extends`)."""
    path = _find(name_or_path)
    if path in _seen:
        raise ValueError(f"circular 'extends' at {path}")
    with open(path) as f:
        raw = yaml.safe_load(f) or {}
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: top level must be a mapping")
    raw = expand_foreach(raw, str(path))
    parent_name = raw.pop("extends", None)
    if parent_name is None:
        return raw
    parent = load_raw(parent_name, _seen + (path,))
    merged = dict(parent)
    for key, value in raw.items():
        if key in _LIST_KEYS:
            by_name = {entry["name"]: entry for entry in parent.get(key, [])}
            items = []
            for entry in value:
                like = entry if isinstance(entry, str) else entry.get("like")
                if like is not None and like not in by_name:
                    raise ValueError(f"{path}: {key} entry {like!r} not in parent model")
                if isinstance(entry, str):
                    items.append(by_name[entry])
                elif like is not None:
                    items.append({**by_name[like], **{k: v for k, v in entry.items()
                                                      if k != "like"}})
                else:
                    items.append(entry)
            merged[key] = items
        elif key in ("params", "channel_sizes"):
            merged[key] = {**parent.get(key, {}), **value}
        else:
            merged[key] = value
    return merged


def _weighted_by(ic):
    """`weighted_by: estimator.label` -> (estimator, label)."""
    ref = ic.get("weighted_by")
    if ref is None:
        return None
    if not isinstance(ref, str) or "." not in ref:
        raise ValueError(f"interconnection {ic['name']!r}: weighted_by must be 'estimator.label'")
    return tuple(ref.split(".", 1))


def _unseen(ic):
    """`unseen: {estimator, label, half_angle, miss}` -> (estimator, label, half_angle, miss)."""
    u = ic.get("unseen")
    if u is None:
        return None
    try:
        return (u["estimator"], u["label"], u["half_angle"], u["miss"])
    except (KeyError, TypeError):
        raise ValueError(f"interconnection {ic['name']!r}: unseen needs estimator, label, "
                         "half_angle and miss") from None


def spec_from_dict(raw):
    try:
        regs = "aicon_ros.core.regularities"
        estimators = tuple(
            EstimatorSpec(
                name=e["name"],
                labels=tuple(e["labels"]),
                forward=_resolve_fn(e["forward"], regs),
                inputs=tuple(e.get("inputs", [])),
                process_noise=e["process_noise"],
                prior_mean=e["prior"]["mean"],
                prior_std=e["prior"]["std"],
                angles=tuple(e.get("angles", [])),
                manoeuvre=e.get("manoeuvre"),
                agility=e.get("agility"),
                manoeuvre_repeat=e.get("manoeuvre_repeat"),
            )
            for e in raw["estimators"]
        )
        interconnections = tuple(
            InterconnectionSpec(
                name=i["name"],
                constraint=_resolve_fn(i["constraint"], regs),
                estimators=tuple(i["estimators"]),
                channels=tuple(i["channels"]),
                noise=i["noise"],
                weight=_weighted_by(i),
                floor=i.get("floor"),
                adapt_noise=bool(i.get("adapt_noise", False)),
                noise_like=i.get("noise_like"),
                match_floor=bool(i.get("match_floor", False)),
                second_order=bool(i.get("second_order", False)),
                unseen=_unseen(i),
            )
            for i in raw["interconnections"]
        )
        goals = tuple(
            GoalSpec(
                name=g["name"],
                fn=_resolve_fn(g["fn"], "aicon_ros.core.goals"),
                weight=g["weight"],
                args=tuple(sorted((g.get("args") or {}).items())),
            )
            for g in raw["goals"]
        )
        sizes = raw.get("channel_sizes", {})
        used = []
        for i in interconnections:
            for ch in i.channels:
                if ch not in sizes:
                    raise ValueError(f"channel {ch!r} has no entry in channel_sizes")
                if ch not in [u for u, _ in used]:
                    used.append((ch, int(sizes[ch])))
        act = raw["action"]
        limits = tuple(LimitSpec(tuple(lim["indices"]), lim["param"]) for lim in act["limits"])
        return ModelSpec(
            name=raw["name"],
            action_labels=tuple(act["labels"]),
            limits=limits,
            estimators=estimators,
            interconnections=interconnections,
            goals=goals,
            channels=tuple(used),
            params=dict(raw.get("params", {})),
            features=tuple(raw.get("features", ())),
            iterations=int(raw.get("filter", {}).get("iterations", 1)),
            break_nis=_break_nis(raw.get("filter", {})),
            covariance_at=_covariance_at(raw.get("filter", {})),
            horizon=int(act.get("horizon", 1)),
        )
    except KeyError as e:
        raise ValueError(f"model {raw.get('name', '?')!r}: missing key {e}") from e


def _break_nis(filt):
    """`filter: break_nis` (docs/design.md "Break size"): a positive number or absent."""
    value = filt.get("break_nis")
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ValueError(f"filter.break_nis: {value!r} must be a positive number (NIS per "
                         "dimension) or absent (the gate)")
    return float(value)


COVARIANCE_AT = ("last", "prior")


def _covariance_at(filt):
    """`filter: covariance_at` (docs/design.md "Iterated EKF with a line search"): where the
    iterated update linearises for its covariance, "last" (the last iterate) or "prior" (the
    prior mean)."""
    value = filt.get("covariance_at", "last")
    if value not in COVARIANCE_AT:
        raise ValueError(f"filter.covariance_at: {value!r} must be one of "
                         f"{', '.join(COVARIANCE_AT)}")
    return value


def load_spec(name_or_path) -> ModelSpec:
    return spec_from_dict(load_raw(name_or_path))


@lru_cache(maxsize=None)
def _load_cached(name_or_path):
    return CompiledModel(load_spec(name_or_path))


def load_model(name_or_path, cache=True) -> CompiledModel:
    """Compile a model by name (config/models/<name>.yaml) or YAML path. Cached per name so
    repeated loads share jitted functions."""
    if cache:
        return _load_cached(str(name_or_path))
    return CompiledModel(load_spec(name_or_path))
