"""Engine models: slider-crank kinematics (:mod:`.kinematics`), cylinder pressure from a trace or
a calibrated single-zone model (:mod:`.pressure`), piston inertia and side thrust (:mod:`.slap`)."""
