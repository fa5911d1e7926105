"""Neural network modules (pure PyTorch): backbones, deformable attention, and (issue 4) the ProDrive model."""
