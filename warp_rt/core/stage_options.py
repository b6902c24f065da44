"""How a USD stage is opened and composed: strictness, variant selections, payloads, purposes, default light.

Plain data (no pxr): :class:`StageOptions` is what ``warp_rt.load_stage`` and the
``--strict``, ``--variant``, ``--load``, ``--purpose`` and ``--no-default-light``
command-line options produce; the importer (``warp_rt.usd.stage``) applies it.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import SettingsError

#: ``--load`` values: load every payload (what usdview does) or none of them.
LOAD_MODES = ("all", "none")

#: Purposes a user may add to the always drawn ``default`` one (UsdGeom's purpose tokens).
PURPOSES = ("render", "proxy", "guide")

#: What a final-quality render draws when no purpose is asked for.
DEFAULT_PURPOSES = ("render",)


@dataclass(frozen=True)
class VariantSelection:
    """``--variant PRIM:SET=VALUE``: select VALUE in variant set SET of the prim at PRIM."""

    prim: str
    variant_set: str
    value: str

    def __str__(self) -> str:
        return f"{self.prim}:{self.variant_set}={self.value}"


@dataclass(frozen=True)
class StageOptions:
    """Composition and drawing choices made when a stage is opened.

    Attributes:
        strict: composition errors (a reference, payload or sublayer that cannot be
            resolved or read) are fatal instead of warnings.
        variants: variant selections, applied in order on the session layer.
        load: "all" (every payload loaded) or "none".
        purposes: purposes drawn besides ``default`` (subset of :data:`PURPOSES`).
        default_light: light a stage without lights and emissive materials with the
            default rig (``warp_rt.core.default_light``).
        view_camera: the camera the stage will be rendered through (``--camera``; None: the
            renderer's choice), for the automatic subdivision level (``warp_rt.usd.subdiv_lod``).
        view_resolution: (width, height) of that render [pixels]; None: the stage's
            RenderSettings, else 640x480.
    """

    strict: bool = False
    variants: tuple[VariantSelection, ...] = ()
    load: str = "all"
    purposes: tuple[str, ...] = DEFAULT_PURPOSES
    default_light: bool = True
    view_camera: str | None = None
    view_resolution: tuple[int, int] | None = None

    def validate(self) -> "StageOptions":
        """Raise SettingsError naming the option when a value is invalid; returns self."""
        if self.load not in LOAD_MODES:
            raise SettingsError(f"--load {self.load!r}: expected one of {', '.join(LOAD_MODES)}")
        for p in self.purposes:
            if p not in PURPOSES:
                raise SettingsError(f"--purpose {p!r}: expected a comma list of {', '.join(PURPOSES)}")
        for v in self.variants:
            if not isinstance(v, VariantSelection):
                raise SettingsError(f"variants must be VariantSelection values, got {v!r}")
        res = self.view_resolution
        if res is not None and not (isinstance(res, tuple) and len(res) == 2
                                    and all(isinstance(x, int) and not isinstance(x, bool) and x > 0 for x in res)):
            raise SettingsError(f"view_resolution must be (width, height) in pixels, got {res!r}")
        if self.view_camera is not None and not isinstance(self.view_camera, str):
            raise SettingsError(f"view_camera must be a camera prim path, got {self.view_camera!r}")
        return self


def parse_variant(text: str) -> VariantSelection:
    """``PRIM:SET=VALUE`` -> VariantSelection; SettingsError on a malformed spec.

    The prim path is everything before the last ``:`` that precedes ``=``
    (prim paths hold no ``:``, variant set names may not either).
    """
    head, eq, value = text.partition("=")
    prim, colon, vset = head.rpartition(":")
    if not eq or not colon or not prim.startswith("/") or not vset or not value:
        raise SettingsError(f"--variant {text!r}: expected PRIM:SET=VALUE, e.g. /Teapot:modelingVariant=Fancy")
    return VariantSelection(prim, vset, value)


def parse_purposes(text: str) -> tuple[str, ...]:
    """``render,proxy`` -> ("render", "proxy"); SettingsError on an unknown purpose or an empty list."""
    items = tuple(dict.fromkeys(p.strip() for p in text.split(",") if p.strip()))
    if not items:
        raise SettingsError(f"--purpose {text!r}: expected a comma list of {', '.join(PURPOSES)}")
    for p in items:
        if p not in PURPOSES:
            raise SettingsError(f"--purpose {p!r}: expected a comma list of {', '.join(PURPOSES)}")
    return items


def add_stage_arguments(parser) -> None:
    """Add --strict, --variant, --load, --purpose and --no-default-light to an argparse (sub)parser."""
    g = parser.add_argument_group("stage")
    g.add_argument("--strict", action="store_true",
                   help="fail on a reference, payload or sublayer that cannot be opened (default: warn, render the rest)")
    g.add_argument("--variant", action="append", default=[], metavar="PRIM:SET=VALUE",
                   help="select a variant before composing (repeatable)")
    g.add_argument("--load", default="all", choices=LOAD_MODES, help="payloads to load (default all)")
    g.add_argument("--purpose", default=",".join(DEFAULT_PURPOSES),
                   help="comma list of purposes drawn besides default: render, proxy, guide (default render)")
    g.add_argument("--no-default-light", action="store_true",
                   help="do not light a stage that has no light and no emissive material")


def options_from_args(args) -> StageOptions:
    """StageOptions from the arguments added by :func:`add_stage_arguments`."""
    return StageOptions(
        strict=bool(args.strict),
        variants=tuple(parse_variant(v) for v in args.variant),
        load=args.load,
        purposes=parse_purposes(args.purpose),
        default_light=not args.no_default_light,
        view_camera=getattr(args, "camera", None),
        view_resolution=_view_resolution(args),
    ).validate()


def _view_resolution(args) -> tuple[int, int] | None:
    """(width, height) of ``--width``/``--height`` when the command has both, else None (see StageOptions)."""
    width, height = getattr(args, "width", None), getattr(args, "height", None)
    if isinstance(width, int) and isinstance(height, int) and width > 0 and height > 0:
        return (width, height)
    return None
