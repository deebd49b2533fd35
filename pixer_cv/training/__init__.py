"""Three-stage PIXER training: SiLK (stage 1), Bayesian SiLK + KL (stage 2), uncertainty head (stage 3)."""
