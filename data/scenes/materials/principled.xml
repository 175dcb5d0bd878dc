<!-- principled, principledthin and pplastic: five spheres on a rough pplastic floor under the sky map
     and a spot light (a dielectric-like base with textured base_color and sheen, an
     anisotropic tinted metal, a transmitting glass-like sphere with clearcoat, a rough
     clearcoated paint, a flat fake-subsurface one), and a thin leaf behind them lit from
     behind, with specular and diffuse transmission. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="resx" value="160"/>
    <default name="resy" value="80"/>
    <integrator type="path">
        <integer name="max_depth" value="8"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 1.6, 7" target="0, 0.6, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$resx"/>
            <integer name="height" value="$resy"/>
            <rfilter type="tent"/>
        </film>
    </sensor>

    <emitter type="envmap">
        <string name="filename" value="sky.exr"/>
        <float name="scale" value="0.8"/>
    </emitter>
    <emitter type="spot">
        <transform name="to_world"><lookat origin="-2, 4, 3" target="0, 0, 0" up="0, 1, 0"/></transform>
        <rgb name="intensity" value="30, 27, 24"/>
        <float name="cutoff_angle" value="35"/>
    </emitter>
    <emitter type="spot">
        <transform name="to_world"><lookat origin="1, 2.5, -4" target="0, 1.5, -1.5" up="0, 1, 0"/></transform>
        <rgb name="intensity" value="20, 24, 20"/>
        <float name="cutoff_angle" value="25"/>
    </emitter>

    <shape type="rectangle">
        <transform name="to_world"><scale value="20"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="pplastic">
            <rgb name="diffuse_reflectance" value="0.45"/>
            <float name="alpha" value="0.25"/>
            <string name="distribution" value="ggx"/>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="-3" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <bsdf type="principled">
            <texture name="base_color" type="checkerboard">
                <rgb name="color0" value="0.8, 0.2, 0.1"/>
                <rgb name="color1" value="0.1, 0.3, 0.8"/>
                <transform name="to_uv"><scale x="8" y="4"/></transform>
            </texture>
            <float name="roughness" value="0.4"/>
            <float name="sheen" value="0.7"/>
            <float name="sheen_tint" value="0.5"/>
            <float name="specular" value="0.6"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-1.5" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <bsdf type="principled">
            <rgb name="base_color" value="0.95, 0.64, 0.54"/>
            <float name="metallic" value="0.9"/>
            <float name="roughness" value="0.35"/>
            <float name="anisotropic" value="0.8"/>
            <float name="spec_tint" value="0.3"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <bsdf type="principled">
            <rgb name="base_color" value="0.9, 0.95, 0.85"/>
            <float name="spec_trans" value="0.9"/>
            <float name="roughness" value="0.2"/>
            <float name="eta" value="1.45"/>
            <float name="clearcoat" value="0.5"/>
            <float name="clearcoat_gloss" value="0.8"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.5" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <bsdf type="principled">
            <rgb name="base_color" value="0.1, 0.45, 0.15"/>
            <float name="roughness" value="0.7"/>
            <float name="clearcoat" value="1"/>
            <float name="clearcoat_gloss" value="0.3"/>
            <float name="metallic" value="0.2"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="3" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <bsdf type="principled">
            <rgb name="base_color" value="0.85, 0.75, 0.6"/>
            <float name="roughness" value="0.8"/>
            <float name="flatness" value="0.8"/>
            <float name="spec_trans" value="0.3"/>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="1.6" y="0.9"/><rotate y="1" angle="15"/><translate x="0.5" y="1.5" z="-1.5"/>
        </transform>
        <bsdf type="principledthin">
            <rgb name="base_color" value="0.3, 0.6, 0.15"/>
            <float name="roughness" value="0.45"/>
            <float name="spec_trans" value="0.4"/>
            <float name="diff_trans" value="1.2"/>
            <float name="eta" value="1.4"/>
            <float name="sheen" value="0.3"/>
        </bsdf>
    </shape>
</scene>
