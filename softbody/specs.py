"""The scene schema's items (strict pydantic models): the simulation settings, bodies and their materials,
air and pressure, colliders, rigid bodies, joints, impulse settings and probes.  :class:`softbody.scene.SceneSpec`
holds them; :mod:`softbody.scene` reads files, applies ``--set`` overrides and words the errors.  Nothing here
imports Taichi.
"""
from __future__ import annotations

import math
from typing import Any, List, Literal, Optional, Union

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator
from typing_extensions import Annotated

INTEGRATORS = ("explicit_euler", "symplectic_euler", "verlet", "rk4", "implicit_euler")
CLOTH_PINS = ("corners", "edge_top", "edge_bottom", "edge_left", "edge_right",
              "corner_bottom_left", "corner_bottom_right", "corner_top_left", "corner_top_right")
ROPE_PINS = ("start", "end")
#: frames one run may write (duration x frame_rate)
MAX_FRAMES = 1e5


def _unit(unit: str, **kw):
    return Field(json_schema_extra={"unit": unit}, **kw)


Vec3 = Annotated[List[float], Field(min_length=3, max_length=3)]
Vec2 = Annotated[List[float], Field(min_length=2, max_length=2)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


class SimulationSpec(_Strict):
    duration: float = _unit("s", gt=0)
    dt: Any = "auto"
    dt_safety: float = _unit("fraction of the stability limit", default=0.5, gt=0, le=1)
    integrator: Literal[INTEGRATORS] = "symplectic_euler"  # type: ignore[valid-type]
    gravity: Vec3 = _unit("m/s^2", default=[0.0, -9.81, 0.0])
    frame_rate: float = _unit("frames per simulated second", default=30.0, gt=0)
    precision: Literal["f32", "f64"] = "f32"
    probe_rate: Any = None
    execution: Literal["auto", "serial", "parallel"] = "auto"
    cg_tolerance: float = _unit("relative residual (implicit_euler)", default=1e-6, gt=0, lt=1)
    cg_max_iterations: int = Field(default=200, ge=1)
    body_contact: bool = False
    node_contact_stiffness: float = _unit("N/m", default=1000.0, gt=0)
    node_contact_damping: float = _unit("N s/m", default=0.0, ge=0)

    @field_validator("dt")
    @classmethod
    def _dt(cls, v):
        if v == "auto" or (_is_number(v) and v > 0):
            return v
        raise ValueError(f'must be a positive time step in s or "auto", got {v!r}')

    @field_validator("probe_rate")
    @classmethod
    def _probe_rate(cls, v):
        if v is None or v == "step" or (_is_number(v) and v > 0):
            return v
        raise ValueError(f'must be a positive rate in Hz or "step", got {v!r}')

    @model_validator(mode="after")
    def _frames(self):
        frames = self.duration * self.frame_rate
        if frames > MAX_FRAMES:
            raise _LocatedError("simulation.frame_rate", f"duration x frame_rate = {frames:.3g} frames; at most "
                                f"{MAX_FRAMES:g} frames a run (each writes a .vtu file per body), got "
                                f"{self.frame_rate:g} frames per simulated second")
        return self


def _nonzero(v, what: str):
    """``v`` unchanged if it is not the zero vector, else a ValueError naming ``what`` it must be."""
    if math.sqrt(sum(c * c for c in v)) < 1e-12:
        raise ValueError(f"must be a non-zero {what}, got {v!r}")
    return v


def _color(v: Optional[str]) -> Optional[str]:
    """A colour for pictures: ``"#rrggbb"`` or a CSS colour name (``"white"``, ``"darkgreen"``), lower case."""
    if v is None:
        return v
    import re

    text = v.strip().lower()
    if re.fullmatch(r"#[0-9a-f]{6}", text):
        return text
    from matplotlib.colors import CSS4_COLORS  # only when a colour is named (the import takes ~0.5 s)

    if text not in CSS4_COLORS:
        raise ValueError(f'must be "#rrggbb" or a CSS colour name ("white", "darkgreen", ...), got {v!r}')
    return text


#: ``color`` key of a body, collider or rigid body: how pictures draw it (``softbody render``)
ColorKey = Annotated[Optional[str], AfterValidator(_color)]


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


class _DamageKeys(_Strict):
    """Tearing and plasticity of a body's springs (or of one spring family): kernels/damage.py."""

    tear_strain: Optional[float] = _unit("strain (l - L) / L, dimensionless, beyond which a spring breaks for good",
                                         default=None, gt=0)
    yield_strain: Optional[float] = _unit("strain |l - L| / L, dimensionless, beyond which the rest length L "
                                          "creeps", default=None, gt=0)
    plastic_rate: Optional[float] = _unit("1/s, how fast L creeps beyond yield_strain", default=None, gt=0)

    @model_validator(mode="after")
    def _yield_with_rate(self):
        if (self.yield_strain is None) != (self.plastic_rate is None):
            raise ValueError("yield_strain (strain, > 0) and plastic_rate (1/s, > 0) go together: give both or "
                             "neither")
        return self


class SpringSetSpec(_DamageKeys):
    stiffness: float = _unit("N/m", gt=0)
    damping: float = _unit("N s/m", default=0.0, ge=0)


class _Material(_Strict):
    damping_time: float = _unit("s (each spring's damping c = k x damping_time: a Kelvin-Voigt loss, "
                                "the same at every resolution)", default=0.0, ge=0)


class RopeMaterial(_Material):
    """A rope in physical units: mass per length and axial stiffness EA."""

    linear_density: float = _unit("kg/m", gt=0)
    axial_stiffness: float = _unit("N (EA: Young's modulus x cross-section)", gt=0)
    bending_rigidity: Optional[float] = _unit("N m^2 (EI; none: the rope bends freely)", default=None, gt=0)


class ClothMaterial(_Material):
    """A sheet in physical units: mass per area and stretch modulus (Young's modulus x thickness)."""

    areal_density: float = _unit("kg/m^2", gt=0)
    stretch_modulus: float = _unit("N/m (Young's modulus x thickness; Poisson ratio 1/3 implied unless "
                                   "shear_modulus is given)", gt=0)
    shear_modulus: Optional[float] = _unit("N/m (in-plane shear modulus x thickness; none: 3/8 of the stretch "
                                           "modulus, an isotropic sheet)", default=None, gt=0)
    bending_rigidity: Optional[float] = _unit("N m (bending moment per width per curvature, along the grid "
                                              "axes; none: no bending stiffness)", default=None, gt=0)


class SolidMaterial(_Material):
    """A solid in physical units: density and Young's modulus."""

    density: float = _unit("kg/m^3", gt=0)
    young_modulus: float = _unit("Pa (Poisson ratio 0.35 implied by the lattice)", gt=0)


#: keys that a ``material`` replaces: the per-spring and per-node raw values
_RAW_KEYS = ("stiffness", "damping", "mass", "node_mass", "shear")


def _material_alone(spec):
    """A body with ``material`` takes its springs and masses from it: raw values beside it are refused."""
    if getattr(spec, "material", None) is not None:
        given = [k for k in _RAW_KEYS if k in spec.model_fields_set]
        if given:
            raise ValueError(f"material sets the springs and masses; remove {', '.join(given)} (or remove "
                             "material to give raw per-spring values)")
        if getattr(spec.material, "bending_rigidity", None) is not None and getattr(spec, "bend", None) is not None:
            raise ValueError("material.bending_rigidity sets the bending springs; remove bend")
    return spec


class AirBodySpec(_Strict):
    """A body's aerodynamic coefficients (``air = { ... }``; kernels/air.py has the model)."""

    drag: float = _unit("C_d, normal drag coefficient", default=1.0, ge=0)
    lift: float = _unit("C_l, lift coefficient", default=0.0, ge=0)
    tangential_drag: float = _unit("C_t, drag coefficient of the velocity along the surface", default=0.0, ge=0)


class PressureSpec(_Strict):
    """Gas inside a closed shell (``pressure = { ... }``; kernels/pressure.py)."""

    model: Literal["gauge", "ideal_gas"] = "gauge"
    gauge: Optional[float] = _unit("Pa (constant pressure difference inside - outside; model = \"gauge\")",
                                   default=None)
    initial: Optional[float] = _unit("Pa (the gas pressure at the rest volume; model = \"ideal_gas\")",
                                     default=None, gt=0)
    ambient: float = _unit("Pa (outside pressure, subtracted from the gas pressure; model = \"ideal_gas\")",
                           default=0.0, ge=0)

    @model_validator(mode="after")
    def _keys(self):
        if self.model == "gauge" and (self.gauge is None or self.initial is not None):
            raise ValueError('model = "gauge" takes gauge = pressure difference in Pa (and no initial)')
        if self.model == "ideal_gas" and (self.initial is None or self.gauge is not None):
            raise ValueError('model = "ideal_gas" takes initial = the gas pressure at the rest volume in Pa '
                             '(and no gauge)')
        return self


class _SurfaceLoads(_Strict):
    """Keys of bodies with surface triangles (cloth, mesh shells): air and pressure loads."""

    air: Optional[AirBodySpec] = None
    pressure: Optional[PressureSpec] = None


class GustSpec(_Strict):
    amplitude: float = _unit("m/s (RMS speed of the gust velocity)", gt=0)
    period: float = _unit("s (mean period of the gust modes)", gt=0)
    seed: int = 0
    modes: int = Field(default=4, ge=1, le=32)
    wavelength: Optional[float] = _unit("m (gusts travel as waves of about this length; none: uniform in space)",
                                        default=None, gt=0)


class AirSpec(_Strict):
    """The ``[air]`` table: the air the bodies with ``air`` move through."""

    density: float = _unit("kg/m^3", default=1.2, ge=0)
    wind: Vec3 = _unit("m/s", default=[0.0, 0.0, 0.0])
    gust: Optional[GustSpec] = None


class _BodyBase(_DamageKeys):
    name: Optional[str] = None
    mass: Optional[float] = _unit("kg (total)", default=None, gt=0)
    node_mass: Optional[float] = _unit("kg", default=None, gt=0)
    stiffness: float = _unit("N/m", default=1000.0, gt=0)
    damping: float = _unit("N s/m", default=0.0, ge=0)
    radius: float = _unit("m", default=0.0, ge=0)
    pin: List[Union[Annotated[int, Field(ge=0)], str]] = []
    velocity: Vec3 = _unit("m/s", default=[0.0, 0.0, 0.0])
    self_collision: bool = False
    color: ColorKey = None

    @field_validator("pin", mode="before")
    @classmethod
    def _one_pin(cls, v):
        """A single pin (``pin = "corners"`` or ``pin = 0``) is a list of one."""
        return [v] if isinstance(v, str) or (isinstance(v, int) and not isinstance(v, bool)) else v

    @model_validator(mode="after")
    def _one_mass(self):
        if self.mass is not None and self.node_mass is not None:
            raise ValueError("give either mass (total, kg) or node_mass (kg per node), not both")
        return self


class PointsSpec(_BodyBase):
    type: Literal["points"]
    positions: Annotated[List[Vec3], Field(min_length=1)]
    masses: Optional[List[Annotated[float, Field(gt=0)]]] = None
    velocities: Optional[List[Vec3]] = None
    springs: List[List[Union[int, float]]] = []

    @field_validator("springs")
    @classmethod
    def _springs(cls, springs):
        for n, s in enumerate(springs):
            if len(s) not in (2, 5) or not all(isinstance(i, int) and not isinstance(i, bool) for i in s[:2]):
                raise ValueError(f"springs[{n}] must be [i, j] or [i, j, k, c, rest] with integer node "
                                 f"indices, got {s!r}")
            if len(s) == 5 and not (s[2] > 0 and s[3] >= 0 and s[4] > 0):
                raise ValueError(f"springs[{n}] needs k > 0 N/m, c >= 0 N s/m, rest > 0 m, got {s!r}")
        return springs


class RopeSpec(_BodyBase):
    type: Literal["rope"]
    start: Vec3 = _unit("m")
    end: Vec3 = _unit("m")
    nodes: int = Field(ge=2)
    material: Optional[RopeMaterial] = None

    _material = model_validator(mode="after")(_material_alone)


class ClothSpec(_BodyBase, _SurfaceLoads):
    type: Literal["cloth"]
    origin: Vec3 = _unit("m", default=[0.0, 0.0, 0.0])
    size: Vec2 = _unit("m")
    resolution: Annotated[List[Annotated[int, Field(ge=2)]], Field(min_length=2, max_length=2)]
    plane: Literal["xy", "yx", "xz", "zx", "yz", "zy"] = "xz"
    shear: Optional[SpringSetSpec] = None
    bend: Optional[SpringSetSpec] = None
    material: Optional[ClothMaterial] = None

    _material = model_validator(mode="after")(_material_alone)

    @field_validator("size")
    @classmethod
    def _size(cls, v):
        if min(v) <= 0:
            raise ValueError(f"both sides must be > 0 m, got {v!r}")
        return v


class BlockSpec(_BodyBase):
    type: Literal["block"]
    origin: Vec3 = _unit("m", default=[0.0, 0.0, 0.0])
    size: Vec3 = _unit("m")
    resolution: Annotated[List[Annotated[int, Field(ge=2)]], Field(min_length=3, max_length=3)]
    material: Optional[SolidMaterial] = None

    _material = model_validator(mode="after")(_material_alone)

    @field_validator("size")
    @classmethod
    def _size(cls, v):
        if min(v) <= 0:
            raise ValueError(f"all sides must be > 0 m, got {v!r}")
        return v


class _MeshFile(_Strict):
    """A mesh file and how to place it: the keys mesh bodies and mesh colliders share."""

    file: str = Field(min_length=1)
    scale: Union[float, Vec3] = 1.0
    translate: Vec3 = _unit("m", default=[0.0, 0.0, 0.0])
    rotate: Vec3 = _unit("degrees, x then y then z", default=[0.0, 0.0, 0.0])

    @field_validator("scale")
    @classmethod
    def _scale(cls, v):
        if min(v if isinstance(v, list) else [v]) <= 0:
            raise ValueError(f"must be > 0 (one factor, or [sx, sy, sz]), got {v!r}")
        return v


class MeshSpec(_BodyBase, _MeshFile, _SurfaceLoads):
    type: Literal["mesh"]
    bend_stiffness: Optional[float] = _unit("N/m", default=None, gt=0)
    bend_damping: float = _unit("N s/m", default=0.0, ge=0)
    fill: Optional[Literal["lattice"]] = None
    resolution: Optional[int] = Field(default=None, ge=2, json_schema_extra={"unit": "lattice nodes along the longest side"})
    material: Optional[SolidMaterial] = None  # tetrahedral solids only (build/mesh.py)

    _material = model_validator(mode="after")(_material_alone)

    @model_validator(mode="after")
    def _fill(self):
        if (self.fill is None) != (self.resolution is None):
            raise ValueError('fill = "lattice" and resolution (lattice nodes along the longest side) go together')
        return self


BodySpec = Annotated[Union[PointsSpec, RopeSpec, ClothSpec, BlockSpec, MeshSpec], Field(discriminator="type")]


class _ColliderBase(_Strict):
    name: Optional[str] = None
    stiffness: float = _unit("N/m", default=1.0e4, gt=0)
    damping: float = _unit("N s/m", default=0.0, ge=0)
    friction: float = _unit("Coulomb mu", default=0.0, ge=0)
    velocity: Vec3 = _unit("m/s", default=[0.0, 0.0, 0.0])
    angular_velocity: Vec3 = _unit("rad/s", default=[0.0, 0.0, 0.0])
    response: Literal["penalty", "impulse", "projection"] = "penalty"
    restitution: float = _unit("coefficient e (response = \"impulse\")", default=0.0, ge=0, le=1)
    color: ColorKey = None

    @property
    def moving(self) -> bool:
        return any(self.velocity) or any(self.angular_velocity)


class PlaneSpec(_ColliderBase):
    shape: Literal["plane"]
    point: Vec3 = _unit("m", default=[0.0, 0.0, 0.0])
    normal: Vec3 = [0.0, 1.0, 0.0]

    @field_validator("normal")
    @classmethod
    def _normal(cls, v):
        return _nonzero(v, "vector")


class SphereSpec(_ColliderBase):
    shape: Literal["sphere"]
    center: Vec3 = _unit("m")
    radius: float = _unit("m", gt=0)


class BoxSpec(_ColliderBase):
    shape: Literal["box"]
    center: Vec3 = _unit("m")
    half_extents: Vec3 = _unit("m")
    rotation: Vec3 = _unit("degrees, x then y then z", default=[0.0, 0.0, 0.0])

    @field_validator("half_extents")
    @classmethod
    def _he(cls, v):
        if min(v) <= 0:
            raise ValueError(f"all half extents must be > 0 m, got {v!r}")
        return v


class CapsuleSpec(_ColliderBase):
    shape: Literal["capsule"]
    a: Vec3 = _unit("m")
    b: Vec3 = _unit("m")
    radius: float = _unit("m", gt=0)

    @model_validator(mode="after")
    def _axis(self):
        if math.dist(self.a, self.b) < 1e-12:
            raise ValueError("a and b must differ (use a sphere for a zero-length capsule)")
        return self


class MeshColliderSpec(_ColliderBase, _MeshFile):
    shape: Literal["mesh"]
    resolution: int = Field(default=64, ge=4, le=512, json_schema_extra={"unit": "grid cells along the longest side"})
    margin: Optional[float] = _unit("m (default: 3 cells + the largest body radius)", default=None, gt=0)



ColliderSpec = Annotated[Union[PlaneSpec, SphereSpec, BoxSpec, CapsuleSpec, MeshColliderSpec],
                         Field(discriminator="shape")]


Vec4 = Annotated[List[float], Field(min_length=4, max_length=4)]


class _RigidBase(_Strict):
    name: Optional[str] = None
    mass: Optional[float] = _unit("kg", default=None, gt=0)
    density: Optional[float] = _unit("kg/m^3", default=None, gt=0)
    position: Vec3 = _unit("m")
    orientation: Vec4 = _unit("quaternion w, x, y, z", default=[1.0, 0.0, 0.0, 0.0])
    velocity: Vec3 = _unit("m/s", default=[0.0, 0.0, 0.0])
    angular_velocity: Vec3 = _unit("rad/s", default=[0.0, 0.0, 0.0])
    restitution: float = _unit("coefficient e", default=0.0, ge=0, le=1)
    friction: float = _unit("Coulomb mu", default=0.5, ge=0)
    stiffness: float = _unit("N/m (penalty contact with soft nodes)", default=1.0e4, gt=0)
    damping: float = _unit("N s/m (penalty contact with soft nodes)", default=0.0, ge=0)
    fixed: bool = False
    color: ColorKey = None

    @field_validator("orientation")
    @classmethod
    def _orientation(cls, v):
        return _nonzero(v, "quaternion [w, x, y, z] (it is normalised)")

    @model_validator(mode="after")
    def _mass(self):
        if self.mass is not None and self.density is not None:
            raise ValueError("give either mass (kg) or density (kg/m^3), not both")
        if self.fixed and (any(self.velocity) or any(self.angular_velocity)):
            raise ValueError("a fixed body never moves: drop velocity and angular_velocity (or fixed)")
        return self


class RigidSphereSpec(_RigidBase):
    shape: Literal["sphere"]
    radius: float = _unit("m", gt=0)


class RigidBoxSpec(_RigidBase):
    shape: Literal["box"]
    half_extents: Vec3 = _unit("m")

    _he = field_validator("half_extents")(BoxSpec._he.__func__)


class RigidCapsuleSpec(_RigidBase):
    shape: Literal["capsule"]
    radius: float = _unit("m", gt=0)
    length: float = _unit("m (between the cap centres, along the local y axis)", gt=0)


RigidSpec = Annotated[Union[RigidSphereSpec, RigidBoxSpec, RigidCapsuleSpec], Field(discriminator="shape")]


class JointEndSpec(_Strict):
    rigid: Optional[str] = None
    point: Vec3 = _unit("m, in the rigid body's frame", default=[0.0, 0.0, 0.0])
    body: Optional[str] = None
    node: Optional[int] = Field(default=None, ge=0)

    @model_validator(mode="after")
    def _one_end(self):
        if (self.rigid is None) == (self.body is None) or (self.body is None) != (self.node is None):
            raise ValueError("give either rigid (a rigid body's name, with an optional point) or body and node "
                             "(a soft node)")
        return self


class JointSpec(_Strict):
    name: Optional[str] = None
    type: Literal["distance"]
    a: JointEndSpec
    b: JointEndSpec
    length: Optional[float] = _unit("m (default: the initial distance)", default=None, ge=0)


class ImpulseSpec(_Strict):
    #: "pgs": ``iterations`` warm-started sweeps of sequential impulses a step and a split position correction;
    #: "soft_step": ``substeps`` substeps of soft contact, each a biased sweep and a relax sweep (rigid/soft.py)
    schedule: Literal["pgs", "soft_step"] = "pgs"
    substeps: int = Field(default=4, ge=1, le=64)
    #: the soft step's most biased sweeps a substep (fewer where ``tolerance`` ends them), and one relax sweep
    substep_iterations: int = Field(default=2, ge=1, le=1000)
    contact_hertz: float = _unit("Hz (the soft step's contact stiffness, at most a quarter of the substep rate)",
                                 default=120.0, gt=0)
    damping_ratio: float = _unit("(the soft step's contact damping, as a ratio of critical)", default=10.0, ge=0)
    push_speed: float = _unit("m/s (the fastest the soft step pushes a penetration out)", default=3.0, gt=0)
    iterations: int = Field(default=20, ge=1, le=10000)
    tolerance: float = _unit("m/s² (the sweeps stop once none changes a contact's relative velocity by more "
                             "than this times dt)", default=0.05, ge=0)
    reuse_distance: float = _unit("m (a box pair keeps last step's contacts while its pose moved less since)",
                                  default=1.0e-5, ge=0)
    beta: float = _unit("1/s (Baumgarte rate, below 1/dt)", default=20.0, ge=0)
    slop: float = _unit("m", default=1.0e-3, ge=0)
    correction: Literal["split", "velocity"] = "split"
    restitution_threshold: float = _unit("m/s", default=0.2, ge=0)
    margin: float = _unit("m", default=0.01, ge=0)
    collision_iterations: int = Field(default=20, ge=0, le=10000)
    warm_start: float = _unit("factor on last step's impulses (0: every step starts cold)", default=1.0, ge=0, le=1)
    warm_friction: float = _unit("further factor on the carried friction impulses", default=0.9, ge=0, le=1)
    #: islands of still bodies sleep (rigid/sleep.py); None (the default): wherever they may, in a scene of rigid
    #: bodies without joints or soft bodies
    sleep: Optional[bool] = None
    sleep_time: float = _unit("s (an island sleeps once every body in it has been still this long)", default=0.5, gt=0)
    sleep_speed: float = _unit("m/s (still: |v| + |w| r below this, r the bounding radius)", default=0.05, ge=0)


class ProbeSpec(_Strict):
    name: Optional[str] = None
    body: str
    #: the node's index in the body; negative counts from the end (-1: the last node, at any resolution)
    node: int


class _LocatedError(ValueError):
    def __init__(self, path: str, message: str):
        super().__init__(message)
        self.path, self.message = path, message
