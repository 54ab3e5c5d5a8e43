"""ASAM OpenSCENARIO 1.x (with straight OpenDRIVE roads) to and from the bench's scenario model.

`importer` maps a `.xosc` scenario onto a format-v1 scenario document (what `mil scenario show`
prints), `distribution` turns a ParameterValueDistribution into a campaign, `exporter` writes a
bench scenario as OpenSCENARIO 1.2 plus an OpenDRIVE road (with scenariogeneration), `schema`
validates against the ASAM XSDs that scenariogeneration ships. See docs/OPENSCENARIO.md.
"""
