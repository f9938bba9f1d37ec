"""ltl_torchrl: grounded semantic parsing into LTL_f on TorchRL."""
