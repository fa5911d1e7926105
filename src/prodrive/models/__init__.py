"""Neural network modules (pure PyTorch): backbones, deformable attention, and the ProDrive model."""
