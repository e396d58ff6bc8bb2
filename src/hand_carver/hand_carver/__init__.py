"""Synchronized multi-camera silhouettes to octree voxel carving, published as PointCloud2."""

__version__ = "0.1.0"
