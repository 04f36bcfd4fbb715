"""A synthesized skill: the library skill implementing the chosen π_d, described by the process.

:func:`synthesized_skill_class` makes a :class:`~mios.skills.skill.Skill` subclass from a
:class:`~mios.taxonomy.synthesis.Synthesis`:

- its type name is the process's name, its roles are the names of the process objects it binds
  (target k of the policy ↔ o_{k+1}, plus any further object the process's conditions name);
- its parameters are the implementing skill's, with the domains f_D derived from the process
  constraints and constants (:func:`~mios.taxonomy.synthesis.derive_domains`);
- on top of the implementing skill's own conditions it checks the process's C_pre, C_err and
  C_suc, evaluated on Ω by :func:`mios.taxonomy.expressions.evaluate` (o1, the manipulated object,
  is at the TCP; a condition with ``during`` applies only in those substates = the graph's
  primitives in order; ``for_s`` must hold that long).

:func:`register_processes` adds such skills to a registry, which is how a daemon serves them
(config ``[skills] processes = [...]`` or ``mios serve --process FILE``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from mios.errors import ValidationError
from mios.skills.condition import Condition
from mios.skills.parameters import ParamSpec
from mios.skills.registry import SkillRegistry
from mios.skills.skill import Skill
from mios.skills.spec import SkillSpec
from mios.taxonomy import expressions as ex
from mios.taxonomy.process import ProcessCondition, ProcessDefinition, load_process
from mios.taxonomy.synthesis import Synthesis, SynthesisError, derive_domains, synthesize
from mios.types import Percept


class ProcessCondition_(Condition):
    """One process condition on Ω (see the module docstring)."""

    def __init__(self, skill: SynthesizedSkill, cond: ProcessCondition, code: str) -> None:
        self.skill = skill
        self.cond = cond
        self.code = code
        self._since: float | None = None

    def initialize(self, p: Percept, t: float) -> None:
        self._since = None

    def check(self, p: Percept, t: float) -> bool:
        c = self.cond
        if c.during and self.skill.substate() not in c.during:
            self._since = None
            return False
        if not ex.evaluate(c.expr, self.skill.env(p, t)):
            self._since = None
            return False
        if c.for_s <= 0.0:
            return True
        if self._since is None:
            self._since = t
        return t - self._since >= c.for_s

    def reason(self, p: Percept, t: float) -> str:
        return f"process condition {self.cond.text!r}"


class SynthesizedSkill(Skill):
    """Base of the generated classes (the implementing library skill is the second base)."""

    synthesis: ClassVar[Synthesis]
    role_of_handle: ClassVar[Mapping[int, str]]  # process object index → this skill's role
    base_role: ClassVar[Mapping[str, str]]  # this skill's role → the library skill's role

    def __init__(
        self,
        objects: Mapping[str, Any] | None = None,
        parameters: Mapping[str, Any] | None = None,
        name: str | None = None,
        cost_weights: Mapping[str, float] | None = None,
    ) -> None:
        self._t0 = 0.0
        super().__init__(objects, parameters, name, cost_weights)

    def pose(self, role: str) -> np.ndarray:
        # the library skill asks for its own role names; answer with the bound process object
        for mine, base in self.base_role.items():
            if base == role:
                return self.objects[mine].O_T_OB
        return self.objects[role].O_T_OB

    def substate(self) -> int:
        """s_π,k: k = the active primitive's position in the graph (1-based), 0 before."""
        if self.active is None or self._graph is None:
            return 0
        return list(self._graph.nodes).index(self.active.name) + 1

    def env(self, p: Percept, t: float) -> ex.Env:
        proc = self.synthesis.process
        poses: dict[int, np.ndarray] = {0: p.O_T_EE, 1: p.O_T_EE}
        for k, role in self.role_of_handle.items():
            poses[k] = self.objects[role].O_T_OB
        regions = {o.handle: o.region for o in proc.objects}
        return ex.Env(poses, ex.quantities_from_wrench(p.O_F_ext, t - self._t0), proc.constants, regions)

    def _conds(self, which: tuple[ProcessCondition, ...], tag: str) -> list[Condition]:
        return [ProcessCondition_(self, c, f"process_{tag}_{i}") for i, c in enumerate(which)]

    def initialize(self, p: Percept) -> None:
        self._t0 = self.clock(p)  # the process time t of the conditions starts with the skill (0)
        super().initialize(p)

    def preconditions(self, p: Percept) -> list[Condition]:
        return [*super().preconditions(p), *self._conds(self.synthesis.process.pre, "pre")]

    def error_conditions(self, p: Percept) -> list[Condition]:
        return [*super().error_conditions(p), *self._conds(self.synthesis.process.err, "err")]

    def success_conditions(self, p: Percept) -> list[Condition]:
        return self._conds(self.synthesis.process.suc, "suc")  # the base Skill has none


def _spec_with_domain(spec: ParamSpec, dom: Mapping[str, Any]) -> ParamSpec:
    def conv(v: Any) -> Any:
        return tuple(float(x) for x in v) if isinstance(v, list | tuple) else float(v)

    return dataclasses.replace(spec, default=conv(dom["default"]), min=conv(dom["min"]), max=conv(dom["max"]))


def synthesized_skill_class(s: Synthesis, registry: SkillRegistry) -> type[Skill]:
    """The skill type for a synthesis (module docstring); SynthesisError if Π0's choice has no
    implementation in this registry."""
    pol = s.policy
    proc = s.process
    if pol.skill is None or pol.skill not in registry:
        raise SynthesisError(
            "policy",
            f"{pol.name} has no implementation in the skill engine",
            valid=sorted({p for p in registry.names()}),
        )
    base: type[Skill] = registry.get(pol.skill)
    bind = s.bindings()  # library role → "oK"
    missing = sorted(set(base.spec.roles) - set(bind))
    if missing:
        raise SynthesisError(
            "policy", f"{pol.name}'s skill {pol.skill} needs roles {missing} the catalogue does not bind"
        )
    handle_role: dict[int, str] = {}
    base_role: dict[str, str] = {}
    for lib_role, h in bind.items():
        k = int(h[1:])
        mine = proc.object(k).name
        handle_role[k] = mine
        base_role[mine] = lib_role
    referenced = set()
    for c in (*proc.pre, *proc.err, *proc.suc, *(st.condition for st in proc.steps)):
        referenced |= ex.objects(c.expr)
    for k in sorted(referenced - {1} - set(handle_role)):
        handle_role[k] = proc.object(k).name
    names = list(handle_role.values())
    if len(set(names)) != len(names):
        raise ValidationError("objects", "the process's object names must be unique", valid=names)
    domains = derive_domains(s, {ps.name: ps.describe() for ps in base.spec.parameters})
    params = tuple(_spec_with_domain(ps, domains[ps.name]) for ps in base.spec.parameters)
    example = None
    if proc.example is not None:
        example = {
            "scene": proc.example.scene,
            "objects": {
                handle_role[int(h[1:])]: v
                for h, v in proc.example.objects.items()
                if int(h[1:]) in handle_role
            },
            "parameters": dict(proc.example.parameters),
        }
    spec = SkillSpec(
        name=proc.name,
        roles=tuple(handle_role[k] for k in sorted(handle_role)),
        parameters=params,
        description=f"synthesized from process {proc.name!r}: {pol.name} on {pol.skill}. {proc.description}",
        policy=pol.name,
        example=example,
    )
    cls = type(
        f"Synthesized_{proc.name}",
        (SynthesizedSkill, base),
        {
            "spec": spec,
            "synthesis": s,
            "role_of_handle": dict(handle_role),
            "base_role": dict(base_role),
            "__module__": __name__,
        },
    )
    return cls


def register_processes(registry: SkillRegistry, paths: Iterable[str | Path]) -> list[str]:
    """Synthesize each process document and register its skill; the registered type names."""
    out = []
    for path in paths:
        proc: ProcessDefinition = load_process(path)
        if proc.name in registry:
            raise ValidationError(
                "process.name", f"{proc.name!r} is already a skill type", valid="another name"
            )
        cls = synthesized_skill_class(synthesize(proc), registry)
        registry.register(cls)
        out.append(proc.name)
    return out


def process_paths(sections: Mapping[str, Any]) -> list[str]:
    """The process documents a daemon config names: ``[skills] processes = ["a.toml", …]``."""
    from mios.errors import ConfigError

    tab = sections.get("skills") or {}
    if not isinstance(tab, Mapping):
        raise ConfigError("config table [skills] must be a table", key="skills")
    bad = sorted(set(tab) - {"processes"})
    if bad:
        raise ConfigError(f"unknown key skills.{bad[0]}", key=f"skills.{bad[0]}", valid=["processes"])
    paths = tab.get("processes", [])
    if not isinstance(paths, list | tuple) or not all(isinstance(x, str) for x in paths):
        raise ConfigError("skills.processes must be a list of file paths", key="skills.processes")
    return list(paths)


def registry_with_processes(paths: Iterable[str | Path]) -> SkillRegistry:
    """The library skills plus one synthesized skill per process document."""
    from mios.skills.registry import default_registry

    reg = default_registry()
    register_processes(reg, paths)
    return reg
