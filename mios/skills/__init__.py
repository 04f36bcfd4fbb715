"""mios.skills: the skill engine — semantic layer (Skill, Alg. 2), manipulation primitives (Alg. 3),
policies (Alg. 4), conditions, parameters with domains, results and the skill registry."""
