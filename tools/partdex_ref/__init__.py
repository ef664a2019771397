"""PyTorch reference of partdex: the network, the diffusion sampler, the hand model, the
consistency measure and selection, the deterministic random streams and the file formats, written
to be the ground truth the Rust runtime is checked against (docs/MODEL.md)."""
