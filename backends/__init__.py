"""saypaint's back ends: each module registers one target (simulated canvas, arm, …)."""
