"""saypaint's back ends: each module is one target (simulated canvas, arm, gantry, cable robot);
``saypaint.catalog`` names them, and nothing is imported here."""
