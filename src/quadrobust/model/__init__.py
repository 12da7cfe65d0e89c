"""The plant: vehicle parameters and presets, equations of motion (spec §1.1) and rotor mixer (§1.3)."""

from quadrobust.model.vehicle import Vehicle, load_vehicle, vehicle_presets

__all__ = ["Vehicle", "load_vehicle", "vehicle_presets"]
