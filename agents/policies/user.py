"""A user's own policy, named ``FILE.py:NAME`` or ``package.module:NAME``.

``NAME`` is either

- a subclass of :class:`~agents.policies.interface.Policy`, built as ``NAME(pt)`` with the
  :class:`~exms_gym.powertrain.Powertrain` of the objective being evaluated; or
- any other callable, ``NAME(inp) -> action``, taking a
  :class:`~agents.policies.interface.PolicyInput` and returning the environment's action
  (one number in [-1, 1]): a stateless policy, wrapped as one.

So ``exms evaluate --policies dp,my_policy.py:soc_keeper`` judges ``soc_keeper`` against
the DP like the shipped policies. (An SB3 model file, ``FILE.zip``, is read by
:mod:`agents.policies.rl`.) An error raised in the user's code, building the policy,
resetting it or acting, comes back as a :class:`PolicyError` that names the policy, the
step, the error and the line of the user's file where it was raised.
"""

from __future__ import annotations

import importlib
import importlib.util
import re
import sys
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from agents.policies.interface import Policy, PolicyError, PolicyInput

__all__ = ["CallablePolicy", "GuardedPolicy", "is_user_policy", "load_user_policy"]

_SPEC = re.compile(r"^(?P<where>[^:]+\.py|[A-Za-z_][\w.]*):(?P<name>[A-Za-z_]\w*)$")


def is_user_policy(spec: str) -> bool:
    """Whether ``spec`` has the form ``FILE.py:NAME`` or ``module:NAME``."""
    return _SPEC.match(spec) is not None


class CallablePolicy(Policy):
    """A plain callable ``fn(inp) -> action`` as a policy."""

    def __init__(self, fn: Any, name: str, objective: str):
        self.fn, self.name, self.objective = fn, name, objective

    def act(self, inp: PolicyInput) -> np.ndarray:
        return self.fn(inp)  # checked by the rollout (agents.policies.rollout.checked_action)


def _line_in(err: BaseException, files: tuple[Path, ...]) -> str:
    """Where in the user's files ``err`` was raised: its innermost frame there."""
    frames = [f for f in traceback.extract_tb(err.__traceback__)
              if Path(f.filename).resolve() in files]  # fmt: skip
    if not frames:
        return ""
    f = frames[-1]
    return f" ({Path(f.filename).name}, line {f.lineno}, in {f.name})"


@contextmanager
def _users_code(spec: str, files: tuple[Path, ...], doing: str) -> Iterator[None]:
    """Turn an error of the user's code into a :class:`PolicyError` that says where."""
    try:
        yield
    except PolicyError:
        raise
    except Exception as err:  # the user's code: its error, named, with its line
        raise PolicyError(
            f"{spec} raised {type(err).__name__}: {err} {doing}{_line_in(err, files)}"
        ) from err


class GuardedPolicy(Policy):
    """A user's policy whose errors name the policy, the step and the user's line."""

    def __init__(self, inner: Policy, spec: str, files: tuple[Path, ...]):
        self.inner, self.spec, self.files = inner, spec, files
        self.name, self.objective = inner.name, inner.objective

    def reset(self, *, seed: int | None = None) -> None:
        with _users_code(self.spec, self.files, "on reset"):
            self.inner.reset(seed=seed)

    def act(self, inp: PolicyInput) -> np.ndarray:
        with _users_code(self.spec, self.files, f"at step {inp.k}"):
            return self.inner.act(inp)

    def describe(self) -> dict[str, Any]:
        with _users_code(self.spec, self.files, "describing itself"):
            return self.inner.describe()


def _module(where: str) -> Any:
    if where.endswith(".py"):
        path = Path(where)
        if not path.is_file():
            raise PolicyError(f"no policy file {where}")
        name = f"exms_user_policy_{abs(hash(str(path.resolve())))}"
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:
            raise PolicyError(f"{where}: not a Python file that can be imported")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except Exception as err:  # the user's code: its error, named, on one line
            raise PolicyError(f"{where}: importing it failed: {type(err).__name__}: {err}") from err
        return module
    try:
        return importlib.import_module(where)
    except ImportError as err:
        raise PolicyError(f"no policy module {where!r}: {err}") from err


def load_user_policy(spec: str, pt: Any) -> Policy:
    """The policy ``spec`` names (see the module), for the powertrain ``pt``.

    Raises:
        PolicyError: a malformed spec, a file or module that is not there or does not
            import, a missing name, or a name that is neither a Policy class nor callable.
    """
    match = _SPEC.match(spec)
    if match is None:
        raise PolicyError(f"a user policy is FILE.py:NAME or module:NAME, got {spec!r}")
    where, name = match["where"], match["name"]
    module = _module(where)
    obj = getattr(module, name, None)
    if obj is None:
        raise PolicyError(f"{where} has no {name!r}")
    files = tuple(Path(f).resolve() for f in (getattr(module, "__file__", None),) if f)
    if isinstance(obj, type) and issubclass(obj, Policy):
        with _users_code(spec, files, "when built"):
            policy = obj(pt)  # type: ignore[call-arg]  # a subclass takes the powertrain
        policy.objective = pt.objective
        return GuardedPolicy(policy, spec, files)
    if isinstance(obj, type) or not callable(obj):
        raise PolicyError(f"{where}:{name} is neither a Policy subclass nor a callable "
                          "fn(inp) -> action")  # fmt: skip
    return GuardedPolicy(CallablePolicy(obj, name, pt.objective), spec, files)
