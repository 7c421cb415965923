"""Models (pure flax.linen modules, params as pytrees, one file per model).

transformer  shared pre-LN blocks, sin-cos positions, patches, pooling, feature selection
m3ae         M3AE encoder/decoder (InstructRL's vision-language encoder), encode_multiscale
pretrain     masked-modelling and contrastive objectives, optimiser, train step and loop
policy       InstructRL causal transformer policy, bc_loss, action layout
clip         CLIP-style dual encoder (CLIP-RL baseline)
bert         post-LN BERT text encoder that loads MiniLM-L6 (BERT-RL baseline)
fusion       Concat and FiLM fusion ablations
features     FeatureConfig/FeatureEncoder: one interface over all of the above
probe        closed-form linear probe for feature quality
weights      official M3AE checkpoint import (restricted unpickler), BERT safetensors import
"""
