"""Controllers: the Snap, Mellinger and Lee controllers, gains from poles, typed specs.

A controller is ``command, memory = controller.step(state, reference, memory)`` with its
gains fixed at construction (:class:`Controller`; subclass it to write your own).  A spec
(:class:`ControllerSpec`) describes a configuration and builds it.
"""

from .._lazy import lazy_exports

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        ".base": ("Command", "Controller", "ControllerStatus", "check_rows", "model_arrays", "model_table"),
        ".gains": (
            "PAPER_POLES",
            "GainConvention",
            "LoopDesign",
            "MellingerGains",
            "PoleSet",
            "SnapGains",
            "cascade_designs",
            "chain_design",
            "mellinger_gains",
            "snap_gains",
            "stack_gains",
            "validate_poles",
        ),
        ".lee": ("LeeController", "LeeGains", "lee_gains"),
        ".mellinger": ("MellingerController",),
        ".motor": ("MotorAwareController", "MotorAwareMemory", "MotorAwareSpec"),
        ".snap": ("SnapAntiWindup", "SnapController", "SnapLaw", "SnapMemory"),
        ".specs": (
            "ControllerSpec",
            "LeeSpec",
            "Loop",
            "MellingerSpec",
            "SnapSpec",
            "build_batch",
            "parse_poles",
            "pole_label",
            "spec_from_dict",
            "spec_from_options",
        ),
    },
)

__all__ = [
    "PAPER_POLES",
    "Command",
    "Controller",
    "ControllerSpec",
    "ControllerStatus",
    "GainConvention",
    "LeeController",
    "LeeGains",
    "LeeSpec",
    "Loop",
    "LoopDesign",
    "MellingerController",
    "MellingerGains",
    "MellingerSpec",
    "MotorAwareController",
    "MotorAwareMemory",
    "MotorAwareSpec",
    "PoleSet",
    "SnapAntiWindup",
    "SnapController",
    "SnapGains",
    "SnapLaw",
    "SnapMemory",
    "SnapSpec",
    "build_batch",
    "cascade_designs",
    "chain_design",
    "check_rows",
    "lee_gains",
    "mellinger_gains",
    "model_arrays",
    "model_table",
    "parse_poles",
    "pole_label",
    "snap_gains",
    "spec_from_dict",
    "spec_from_options",
    "stack_gains",
    "validate_poles",
]
