"""The MIL bench: wires the plant FMU and the controller into runs, campaigns and reports."""
