"""The maps: their options, the pipeline's stages, the gauges and Moebius maps, the sphere and disk mappers."""
