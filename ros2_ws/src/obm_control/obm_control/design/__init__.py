"""H∞ design library (ROS-free): weights, generalized plants, LFTs and polytopes, inertia
uncertainty, γ-iteration synthesis, design files and sensitivity functions (spec §7)."""
