"""Thin pythonfmu adapters, one module per FMU: a variable table and the glue to a model class.

No physics here. The build (:mod:`shakefmu.fmi.build`) copies a module into the FMU with its
``shakefmu.`` imports renamed to the FMU's versioned bundle.
"""
#: FMU model name -> adapter module (under shakefmu.fmus)
ADAPTERS = {
    "HydraulicActuator": "hydraulic_actuator",
    "UniaxialPlatform": "uniaxial_platform",
    "Specimen": "specimen",
    "GroundMotion": "ground_motion",
    "DFCS": "dfcs",
    "ATTC": "attc",
    "SixDofPlatform": "sixdof_platform",
    "SixDofMotion": "sixdof_motion",
    "ADC": "adc",
    "TVC": "tvc",
}
