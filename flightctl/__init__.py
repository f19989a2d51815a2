"""hytrack flight controller: the hybrid global trajectory tracker of Casau et al. and its shell."""
