fusion_module(NAME body TORCH
  SOURCES skeleton.cc body_model.cc contact_sites.cc default_body_data.cc kinematics.cc
          kinematics_torch.cc smplx_model.cc
  DEPS fusion::core)
