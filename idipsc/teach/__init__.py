"""`idipsc teach`: a person demonstrates in the simulator through a browser; IDIPS repairs the policy."""
