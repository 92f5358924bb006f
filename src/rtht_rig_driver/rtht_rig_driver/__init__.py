"""A minimal rig driver: the contract a real actuator's driver node keeps, around a trivial plant."""
