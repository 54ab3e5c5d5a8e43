"""The plant side of the loop: the vehicle FMU, parameter sets, other road users, sensors, road."""
