"""Planar multi-body mechanics: equations of motion from energies via Lagrange's equations.

A system is a tree of rigid links joined by revolute joints, moving in the vertical
(x, z) plane (x horizontal, z up, gravity along -z).  Each link's generalized
coordinate is its joint angle *relative to its parent* (for a root link: relative to
the upright, positive towards +x), so a link's absolute angle is the sum of the joint
angles along its chain.  Elements attach to the links:

* potential elements (gravity, springs between a body point and the ground, rotational
  joint springs, or any user-given potential V(q)),
* dissipative elements (dampers as Rayleigh functions R(q, dq), linear in the rate of a
  point's displacement along a fixed direction, rotational joint dampers, or any
  user-given R),
* forces at points (ground-fixed components) and torques at joints, entered through
  their virtual power, i.e. through the Jacobians of their points of application.

:meth:`MultibodySystem.derive` builds, with CasADi, the kinetic energy T, potential V,
Rayleigh function R, and Lagrange's equations

    d/dt(dT/d dq) - dT/dq + dV/dq + dR/d dq = Q,

written as ``M(q) qdd = rhs(q, dq, inputs)`` with ``M = d^2T/d dq^2`` and

    rhs = Q - dV/dq - dR/d dq + dT/dq - (d/dq dT/d dq) dq.

Every element's contribution to ``rhs`` is kept separately (``EquationsOfMotion.terms``)
so that each additive term of the generalized-force balance can be inspected, e.g. for
its physical dimension.  All quantities may be CasADi SX expressions or floats.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Union

import casadi as ca

Scalar = Union[ca.SX, float, int]

#: Element categories, in the order they appear in the generalized-force balance.
CATEGORIES: tuple[str, ...] = ("inertial", "gravity", "spring", "damper", "force", "torque")


@dataclass
class Link:
    """A rigid link with a revolute joint at its base.

    Parameters
    ----------
    name : str
        Unique name.
    mass : Scalar
        Mass (kg).
    length : Scalar
        Length from its joint to its tip (m).
    parent : str or None
        Name of the parent link; ``None`` for a link pivoted at the ground origin.
    com : Scalar or None
        Distance from the joint to the centre of mass along the link (m);
        default ``length / 2`` (uniform rod).
    inertia : Scalar or None
        Moment of inertia about the centre of mass (kg m^2); default
        ``mass * length**2 / 12`` (uniform slender rod).
    attach : Scalar or None
        Distance along the parent link from the parent's joint to this joint (m);
        default: the parent's tip.  Ignored for root links.
    """

    name: str
    mass: Scalar
    length: Scalar
    parent: str | None = None
    com: Scalar | None = None
    inertia: Scalar | None = None
    attach: Scalar | None = None
    index: int = -1

    def centre(self) -> Scalar:
        """Distance joint -> centre of mass (m)."""
        return self.length / 2 if self.com is None else self.com

    def inertia_com(self) -> Scalar:
        """Moment of inertia about the centre of mass (kg m^2)."""
        return self.mass * self.length**2 / 12 if self.inertia is None else self.inertia


@dataclass
class Kinematics:
    """Positions and velocities of a system's points as SX functions of (q, dq).

    Passed to user-defined potential and dissipation functions.
    """

    system: "MultibodySystem"
    q: ca.SX
    dq: ca.SX

    def angle(self, link: str) -> ca.SX:
        """Absolute angle of ``link`` from the upright (rad)."""
        lk = self.system.link(link)
        th = self.q[lk.index]
        while lk.parent is not None:
            lk = self.system.link(lk.parent)
            th = th + self.q[lk.index]
        return th

    def joint_position(self, link: str) -> ca.SX:
        """Ground-frame position (x, z) of ``link``'s joint (m)."""
        lk = self.system.link(link)
        if lk.parent is None:
            return ca.SX.zeros(2, 1)
        par = self.system.link(lk.parent)
        s = par.length if lk.attach is None else lk.attach
        return self.point(par.name, s)

    def point(self, link: str, s: Scalar) -> ca.SX:
        """Ground-frame position (x, z) of the point at distance ``s`` (m) from
        ``link``'s joint along the link."""
        th = self.angle(link)
        return self.joint_position(link) + s * ca.vertcat(ca.sin(th), ca.cos(th))

    def velocity(self, expr: ca.SX) -> ca.SX:
        """Time derivative of an expression of q along dq (chain rule, ``jtimes``)."""
        return ca.jtimes(expr, self.q, self.dq)

    def at_rest(self, expr: ca.SX) -> ca.SX:
        """``expr`` evaluated at the reference configuration q = 0."""
        return ca.substitute(expr, self.q, ca.DM.zeros(self.q.shape))


@dataclass
class _Element:
    name: str
    category: str
    # potential V(kin), dissipation R(kin), or generalized force Q(kin) with power P(kin)
    potential: Callable[[Kinematics], ca.SX] | None = None
    dissipation: Callable[[Kinematics], ca.SX] | None = None
    gen_force: Callable[[Kinematics], ca.SX] | None = None
    power: Callable[[Kinematics], ca.SX] | None = None


@dataclass
class EquationsOfMotion:
    """Lagrange's equations ``M(q) qdd = rhs(q, dq, inputs)`` of a multi-body system.

    Attributes
    ----------
    q, dq : SX (n x 1)
        Generalized coordinates (rad) and velocities (rad/s).
    M : SX (n x n)
        Mass matrix (kg m^2 for joint angles).
    rhs : SX (n x 1)
        Generalized forces (N m for joint angles): sum of ``terms``.
    terms : dict
        ``element name -> SX (n x 1)``: each element's contribution to ``rhs``;
        ``"inertial"`` holds the velocity-dependent inertial (Coriolis/centrifugal) part.
    categories : dict
        ``element name -> category`` (one of :data:`CATEGORIES`).
    T, V, R : SX
        Kinetic energy (J), potential energy (J), Rayleigh dissipation function (W/2
        for linear dampers: the dissipated power is ``dq . dR/d dq``).
    input_power : SX
        Power of the external forces and joint torques (W).
    """

    q: ca.SX
    dq: ca.SX
    M: ca.SX
    rhs: ca.SX
    terms: dict[str, ca.SX]
    categories: dict[str, str]
    T: ca.SX
    V: ca.SX
    R: ca.SX
    input_power: ca.SX

    def acceleration(self) -> ca.SX:
        """qdd = M^-1 rhs as an SX expression (rad/s^2)."""
        if self.q.numel() == 1:
            return self.rhs / self.M
        return ca.solve(self.M, self.rhs)

    def category_terms(self) -> dict[str, ca.SX]:
        """Sum of the ``terms`` of each category present (N m per joint angle)."""
        out: dict[str, ca.SX] = {}
        for name, term in self.terms.items():
            cat = self.categories[name]
            out[cat] = out[cat] + term if cat in out else term
        return out

    def dissipated_power(self) -> ca.SX:
        """Power removed by the dampers, ``dq . dR/d dq`` (W)."""
        return ca.dot(self.dq, ca.gradient(self.R, self.dq))


@dataclass
class MultibodySystem:
    """A planar tree of rigid links with springs, dampers, forces and torques.

    Parameters
    ----------
    gravity : Scalar
        Gravitational acceleration (m/s^2), acting along -z; 0 disables gravity.
    """

    gravity: Scalar = 0.0
    links: list[Link] = field(default_factory=list)
    elements: list[_Element] = field(default_factory=list)

    # -- structure -------------------------------------------------------------------
    def link(self, name: str) -> Link:
        """The link called ``name``."""
        for lk in self.links:
            if lk.name == name:
                return lk
        raise KeyError(f"no link named {name!r}")

    def add_link(self, name: str, mass: Scalar, length: Scalar, parent: str | None = None,
                 com: Scalar | None = None, inertia: Scalar | None = None,
                 attach: Scalar | None = None) -> Link:
        """Add a rigid link (see :class:`Link`); its joint angle becomes the next q."""
        if any(lk.name == name for lk in self.links):
            raise ValueError(f"duplicate link name {name!r}")
        if parent is not None:
            self.link(parent)
        lk = Link(name, mass, length, parent, com, inertia, attach, index=len(self.links))
        self.links.append(lk)
        return lk

    def _add(self, el: _Element) -> None:
        if el.name in ("inertial", "gravity") or any(e.name == el.name for e in self.elements):
            raise ValueError(f"duplicate element name {el.name!r}")
        self.elements.append(el)

    # -- elements ----------------------------------------------------------------------
    def add_ground_spring(self, name: str, link: str, s: Scalar, stiffness: Scalar,
                          direction: tuple[float, float] = (1.0, 0.0)) -> None:
        """Linear spring (N/m) between the point at distance ``s`` (m) on ``link`` and
        the ground.  Its stretch is the point's displacement from its position at
        q = 0 along the fixed unit ``direction`` (default horizontal)."""
        def V(k: Kinematics) -> ca.SX:
            r = k.point(link, s)
            u = ca.DM(direction)
            stretch = ca.dot(u, r - k.at_rest(r))
            return 0.5 * stiffness * stretch**2
        self._add(_Element(name, "spring", potential=V))

    def add_ground_damper(self, name: str, link: str, s: Scalar, damping: Scalar,
                          direction: tuple[float, float] = (1.0, 0.0)) -> None:
        """Linear damper (N s/m) between the point at distance ``s`` (m) on ``link`` and
        the ground, acting on the rate of the point's displacement along ``direction``:
        Rayleigh function R = d/2 (u . dr/dt)^2."""
        def R(k: Kinematics) -> ca.SX:
            rate = ca.dot(ca.DM(direction), k.velocity(k.point(link, s)))
            return 0.5 * damping * rate**2
        self._add(_Element(name, "damper", dissipation=R))

    def add_joint_spring(self, name: str, link: str, stiffness: Scalar,
                         rest: Scalar = 0.0) -> None:
        """Rotational spring (N m/rad) on ``link``'s joint angle, rest angle ``rest``
        (rad)."""
        def V(k: Kinematics) -> ca.SX:
            return 0.5 * stiffness * (k.q[self.link(link).index] - rest) ** 2
        self._add(_Element(name, "spring", potential=V))

    def add_joint_damper(self, name: str, link: str, damping: Scalar) -> None:
        """Rotational damper (N m s/rad) on ``link``'s joint rate."""
        def R(k: Kinematics) -> ca.SX:
            return 0.5 * damping * k.dq[self.link(link).index] ** 2
        self._add(_Element(name, "damper", dissipation=R))

    def add_potential(self, name: str, V: Callable[[Kinematics], ca.SX],
                      category: str = "spring") -> None:
        """General potential energy V(kinematics) (J)."""
        self._add(_Element(name, category, potential=V))

    def add_dissipation(self, name: str, R: Callable[[Kinematics], ca.SX]) -> None:
        """General Rayleigh dissipation function R(kinematics) (W; the damper forces
        are -dR/d dq)."""
        self._add(_Element(name, "damper", dissipation=R))

    def add_point_force(self, name: str, link: str, s: Scalar, fx: Scalar,
                        fz: Scalar = 0.0) -> None:
        """Force with ground-frame components (fx, fz) (N) at the point at distance
        ``s`` (m) on ``link``.  Generalized force J^T f with J = d r / d q."""
        def Q(k: Kinematics) -> ca.SX:
            J = ca.jacobian(k.point(link, s), k.q)
            return J.T @ ca.vertcat(fx, fz)

        def P(k: Kinematics) -> ca.SX:
            return ca.dot(ca.vertcat(fx, fz), k.velocity(k.point(link, s)))
        self._add(_Element(name, "force", gen_force=Q, power=P))

    def add_joint_torque(self, name: str, link: str, torque: Scalar) -> None:
        """Torque (N m) at ``link``'s joint, acting on the link and reacting on its
        parent (or the ground).  Its virtual power is torque times the joint rate."""
        def Q(k: Kinematics) -> ca.SX:
            rel = k.q[self.link(link).index]
            return ca.jacobian(rel, k.q).T * torque

        def P(k: Kinematics) -> ca.SX:
            return torque * k.velocity(k.q[self.link(link).index])
        self._add(_Element(name, "torque", gen_force=Q, power=P))

    # -- derivation --------------------------------------------------------------------
    def derive(self, q: ca.SX | None = None, dq: ca.SX | None = None) -> EquationsOfMotion:
        """Build ``M(q) qdd = rhs`` by Lagrange's equations.

        Parameters
        ----------
        q, dq : SX, optional
            Symbols to use for the joint angles (rad) and rates (rad/s); created if
            omitted.
        """
        n = len(self.links)
        if n == 0:
            raise ValueError("system has no links")
        q = ca.SX.sym("q", n) if q is None else q
        dq = ca.SX.sym("dq", n) if dq is None else dq
        kin = Kinematics(self, q, dq)

        T = ca.SX(0)
        Vg = ca.SX(0)
        for lk in self.links:
            rc = kin.point(lk.name, lk.centre())
            vc = kin.velocity(rc)
            w = kin.velocity(kin.angle(lk.name))
            T = T + 0.5 * lk.mass * ca.dot(vc, vc) + 0.5 * lk.inertia_com() * w**2
            Vg = Vg + lk.mass * self.gravity * rc[1]

        p = ca.gradient(T, dq)
        M = ca.jacobian(p, dq)
        terms: dict[str, ca.SX] = {}
        cats: dict[str, str] = {}
        terms["inertial"] = ca.gradient(T, q) - ca.jacobian(p, q) @ dq
        cats["inertial"] = "inertial"
        terms["gravity"] = -ca.gradient(Vg, q)
        cats["gravity"] = "gravity"

        V = Vg
        R = ca.SX(0)
        P = ca.SX(0)
        for el in self.elements:
            term = ca.SX.zeros(n, 1)
            if el.potential is not None:
                Ve = el.potential(kin)
                V = V + Ve
                term = term - ca.gradient(Ve, q)
            if el.dissipation is not None:
                Re = el.dissipation(kin)
                R = R + Re
                term = term - ca.gradient(Re, dq)
            if el.gen_force is not None:
                term = term + el.gen_force(kin)
                P = P + el.power(kin)
            terms[el.name] = term
            cats[el.name] = el.category

        rhs = ca.SX.zeros(n, 1)
        for term in terms.values():
            rhs = rhs + term
        return EquationsOfMotion(q, dq, M, rhs, terms, cats, T, V, R, P)


def link_chain(n_links: int, mass: Scalar, length: Scalar, gravity: Scalar = 0.0,
               joint_stiffness: Scalar = 0.0, joint_damping: Scalar = 0.0) -> MultibodySystem:
    """A serial chain of ``n_links`` equal uniform links (an elastic rod discretized as
    a multi-body system): total mass ``mass`` (kg), total length ``length`` (m),
    rotational springs (N m/rad) and dampers (N m s/rad) at every joint."""
    sys = MultibodySystem(gravity=gravity)
    parent = None
    for i in range(n_links):
        name = f"link{i}"
        sys.add_link(name, mass / n_links, length / n_links, parent=parent)
        if not (isinstance(joint_stiffness, (int, float)) and joint_stiffness == 0):
            sys.add_joint_spring(f"spring{i}", name, joint_stiffness)
        if not (isinstance(joint_damping, (int, float)) and joint_damping == 0):
            sys.add_joint_damper(f"damper{i}", name, joint_damping)
        parent = name
    return sys
