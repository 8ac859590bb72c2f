extends: ../../problems/base.yaml
case: bad
model: m_mass_negative.yaml
