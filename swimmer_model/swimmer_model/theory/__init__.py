"""The paper's theoretical section: asymptotics, optima, parameter maps, figures. Pure."""
