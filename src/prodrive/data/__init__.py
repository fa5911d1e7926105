"""NAVSIM v1 IO: log pickles, sensor blobs, scene filters, the scene loader and the format writer."""
