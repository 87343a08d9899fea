"""capsort: capsules carried by Stokes flow through microfluidic sorting devices."""

__version__ = "0.1.0"
