"""Data contracts: the HDF5 dataset format, batch containers, datasets and normalisation."""
