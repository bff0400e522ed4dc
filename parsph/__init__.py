"""parsph: parallel 2-D weakly compressible SPH for tsunami loads on bridge girders."""
__version__ = "0.1.0"
